#!/usr/bin/env bash
# Checks that every C++ file of the repository is formatted as .clang-format says (clang-format 14,
# Debian 12's). Prints each file that is not, with the first lines of the change it needs, and exits
# 1; `scripts/check-format.sh --fix` formats them in place.
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
  --help|-h) sed -n '2,4p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  --fix|"") ;;
  *) echo "check-format.sh: unknown option '$1' (--fix, --help)" >&2; exit 2 ;;
esac
CF=$(command -v clang-format-14 || command -v clang-format || true)
[ -n "$CF" ] || { echo "check-format.sh: clang-format-14 is not installed (apt-get install clang-format-14)" >&2; exit 2; }
mapfile -t files < <(git ls-files '*.cpp' '*.hpp' '*.h' '*.cc')
if [ "${1:-}" = "--fix" ]; then
  "$CF" -i "${files[@]}"
  echo "formatted ${#files[@]} files"
  exit 0
fi
bad=0
for f in "${files[@]}"; do
  if ! "$CF" --dry-run -Werror "$f" > /dev/null 2>&1; then
    bad=$((bad + 1))
    echo "not formatted: $f"
    diff -u "$f" <("$CF" "$f") | sed -n '3,12p' | sed 's/^/    /' || true
  fi
done
if [ "$bad" -gt 0 ]; then
  echo "$bad of ${#files[@]} files are not formatted as .clang-format says: scripts/check-format.sh --fix"
  exit 1
fi
echo "all ${#files[@]} C++ files formatted as .clang-format says"
