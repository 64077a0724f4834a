// `rehab dsp filter|features|trigger`: the DSP library on offline text data (stdin → stdout CSV).
#pragma once

namespace rehab::dsp {

// argv[0] == "dsp", argv[1] is the verb. Returns 0 on success, 1 for bad input data, 2 for a
// usage error (unknown option, bad option value).
int cli_main(int argc, char** argv);

}  // namespace rehab::dsp
