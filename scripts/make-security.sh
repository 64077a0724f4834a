#!/bin/sh
# Creates the DDS Security material of a clinic (openssl only): a clinic CA, an identity
# (certificate + private key) per service and station, a governance document and a permissions
# document per identity, both signed by the CA (S/MIME), and Fast DDS profiles that use them.
#
# usage: scripts/make-security.sh OUT_DIR [--bed-monitor BED]... [--days N] [--org NAME] [--country CC]
#
# OUT_DIR/
#   ca.crt ca.key                 the clinic CA (identity and permissions CA); keep ca.key offline
#   governance.xml governance.p7s what is protected on which domains (signed)
#   <identity>/{cert.pem,key.pem,permissions.xml,permissions.p7s,profiles.xml}
#   profiles.xml                  one participant profile per identity (named like the identity),
#                                 for a host that runs several of them (rehab launch --security)
#
# Least privilege (permissions.xml of each identity, default DENY):
#   aan_coordinator   the only writer of robot and stimulation commands; writes session state,
#                     events, outcomes, safety events and the emergency stop
#   robot_bridge      writes joint state, robot status, safety events, the simulated drive
#   stimulator_bridge writes stimulator status, safety events, the simulated output stage
#   therapist         a therapist station (and rehab launch): session control and emergency stop
#   monitor           the monitoring role: reads every bed, writes nothing
#   monitor_<BED>     (--bed-monitor BED) reads bed BED only: its partition is bed:<BED>
#   the other services write only their own streams and heartbeats.
# Governance: no unauthenticated participant joins; discovery is protected; patient data (EMG,
# features, triggers, pain, the simulated patient), commands, status, session and safety streams
# are encrypted (AES-GCM data protection); heartbeats are signed.
set -eu

usage() {
  sed -n '2,/^set -eu/p' "$0" | sed -e '/^set -eu/d' -e 's/^# \{0,1\}//'
}

OUT=""
DAYS=3650
ORG="Hybrid Rehab Clinic"
COUNTRY="DE"
BED_MONITORS=""
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --bed-monitor) [ $# -ge 2 ] || { echo "make-security.sh: --bed-monitor needs a BED" >&2; exit 2; }
                   case "$2" in *[!A-Za-z0-9_.-]*|"") echo "make-security.sh: --bed-monitor '$2': a bed id is letters, digits, _ . -" >&2; exit 2 ;; esac
                   BED_MONITORS="$BED_MONITORS $2"; shift 2 ;;
    --days) [ $# -ge 2 ] || { echo "make-security.sh: --days needs a number" >&2; exit 2; }
            case "$2" in *[!0-9]*|"") echo "make-security.sh: --days '$2' is not a whole number" >&2; exit 2 ;; esac
            DAYS="$2"; shift 2 ;;
    --org) [ $# -ge 2 ] || { echo "make-security.sh: --org needs a name" >&2; exit 2; }
           case "$2" in *[,=/\"\<\>\&]*) echo "make-security.sh: --org must not contain , = / \" < > &" >&2; exit 2 ;; esac
           ORG="$2"; shift 2 ;;
    --country) [ $# -ge 2 ] || { echo "make-security.sh: --country needs a code" >&2; exit 2; }
               case "$2" in [A-Z][A-Z]) ;; *) echo "make-security.sh: --country '$2' is not a two-letter code" >&2; exit 2 ;; esac
               COUNTRY="$2"; shift 2 ;;
    -*) echo "make-security.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) [ -z "$OUT" ] || { echo "make-security.sh: more than one OUT_DIR ($OUT, $1)" >&2; exit 2; }
       OUT="$1"; shift ;;
  esac
done
[ -n "$OUT" ] || { echo "make-security.sh: OUT_DIR missing (see --help)" >&2; exit 2; }
command -v openssl >/dev/null || { echo "make-security.sh: openssl not found (apt-get install openssl)" >&2; exit 1; }

# Private keys never belong in the repository.
SRC="$(cd "$(dirname "$0")/.." && pwd)"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
case "$OUT/" in
  "$SRC/build/"*) ;;
  "$SRC/"*) echo "make-security.sh: $OUT is inside the source tree; choose a folder outside it (or under build/)" >&2; exit 2 ;;
esac
if [ -e "$OUT/ca.key" ]; then
  echo "make-security.sh: $OUT already holds a CA (ca.key); use an empty folder" >&2
  exit 2
fi
umask 077

# A day of margin for hosts whose clocks differ.
NOT_BEFORE="$(date -u -d "-1 day" +%Y-%m-%dT%H:%M:%S)"
NOT_AFTER="$(date -u -d "+$DAYS days" +%Y-%m-%dT%H:%M:%S)"

# --- clinic CA -----------------------------------------------------------------------------------
openssl ecparam -name prime256v1 -genkey -noout -out "$OUT/ca.key" 2>/dev/null
openssl req -x509 -new -key "$OUT/ca.key" -sha256 -days "$DAYS" -out "$OUT/ca.crt" \
  -subj "/C=$COUNTRY/O=$ORG/CN=$ORG CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,digitalSignature,keyCertSign,cRLSign" 2>/dev/null

sign() {  # S/MIME signature of an XML document by the CA, as Fast DDS reads it
  openssl smime -sign -in "$1" -text -out "$2" -signer "$OUT/ca.crt" -inkey "$OUT/ca.key"
}

# --- governance ----------------------------------------------------------------------------------
topic_rule() {  # topic-expression data-protection
  cat <<EOF
        <topic_rule>
          <topic_expression>$1</topic_expression>
          <enable_discovery_protection>false</enable_discovery_protection>
          <enable_liveliness_protection>false</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>NONE</metadata_protection_kind>
          <data_protection_kind>$2</data_protection_kind>
        </topic_rule>
EOF
}
{
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>232</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>NONE</discovery_protection_kind>
      <liveliness_protection_kind>NONE</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
EOF
  topic_rule "rehab/health/*" SIGN
  topic_rule "*" ENCRYPT
  cat <<EOF
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
} > "$OUT/governance.xml"
sign "$OUT/governance.xml" "$OUT/governance.p7s"

# --- identities and permissions ------------------------------------------------------------------
topics_xml() {  # topic names...
  for t in "$@"; do printf '            <topic>%s</topic>\n' "$t"; done
}
rule_xml() {  # publish|subscribe partition topics...
  kind="$1"; part="$2"; shift 2
  [ $# -gt 0 ] || return 0
  printf '          <%s>\n            <topics>\n' "$kind"
  for t in "$@"; do printf '              <topic>%s</topic>\n' "$t"; done
  printf '            </topics>\n            <partitions><partition>%s</partition></partitions>\n          </%s>\n' "$part" "$kind"
}

HB="rehab/health/heartbeat"
# A process frozen longer than its lease re-announces its endpoints through this topic (writer and
# reader of its own; nothing else uses it).
PROBE="rehab/internal/discovery_probe"
ALL="rehab/*/*"
PROFILES_ALL=""

# identity "publish topics" "subscribe topics" [partition]
identity() {
  name="$1"; pub="$2"; sub="$3"; part="${4:-bed:*}"
  dir="$OUT/$name"
  mkdir -p "$dir"
  openssl ecparam -name prime256v1 -genkey -noout -out "$dir/key.pem" 2>/dev/null
  openssl req -new -key "$dir/key.pem" -out "$dir/cert.csr" -subj "/C=$COUNTRY/O=$ORG/CN=$name" 2>/dev/null
  openssl x509 -req -in "$dir/cert.csr" -CA "$OUT/ca.crt" -CAkey "$OUT/ca.key" -CAcreateserial \
    -days "$DAYS" -sha256 -out "$dir/cert.pem" 2>/dev/null
  rm -f "$dir/cert.csr"
  # shellcheck disable=SC2086  # word splitting of the topic lists is intended
  {
    cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="${name}_grant">
      <subject_name>CN=$name, O=$ORG, C=$COUNTRY</subject_name>
      <validity><not_before>$NOT_BEFORE</not_before><not_after>$NOT_AFTER</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
EOF
    rule_xml publish "$part" $pub
    rule_xml subscribe "$part" $sub
    cat <<EOF
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  } > "$dir/permissions.xml"
  sign "$dir/permissions.xml" "$dir/permissions.p7s"
  participant_profile "$name" "$dir" > "$dir/profiles.xml.part"
  { profiles_head; cat "$dir/profiles.xml.part"; profiles_tail; } > "$dir/profiles.xml"
  PROFILES_ALL="$PROFILES_ALL $dir/profiles.xml.part"
}

profiles_head() {
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- Generated by scripts/make-security.sh: secure participant profiles (UDPv4, 1 s lease). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
EOF
}
profiles_tail() {
  printf '  </profiles>\n</dds>\n'
}
prop() { printf '            <property><name>%s</name><value>%s</value></property>\n' "$1" "$2"; }
participant_profile() {  # name dir
  cat <<EOF
    <participant profile_name="$1">
      <rtps>
        <userTransports><transport_id>rehab_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
            <initialAnnouncements><count>5</count><period><nanosec>50000000</nanosec></period></initialAnnouncements>
          </discovery_config>
        </builtin>
        <propertiesPolicy>
          <properties>
EOF
  prop dds.sec.auth.plugin builtin.PKI-DH
  prop dds.sec.auth.builtin.PKI-DH.identity_ca "file://$OUT/ca.crt"
  prop dds.sec.auth.builtin.PKI-DH.identity_certificate "file://$2/cert.pem"
  prop dds.sec.auth.builtin.PKI-DH.private_key "file://$2/key.pem"
  prop dds.sec.access.plugin builtin.Access-Permissions
  prop dds.sec.access.builtin.Access-Permissions.permissions_ca "file://$OUT/ca.crt"
  prop dds.sec.access.builtin.Access-Permissions.governance "file://$OUT/governance.p7s"
  prop dds.sec.access.builtin.Access-Permissions.permissions "file://$2/permissions.p7s"
  prop dds.sec.crypto.plugin builtin.AES-GCM-GMAC
  cat <<EOF
          </properties>
        </propertiesPolicy>
      </rtps>
    </participant>
EOF
}

identity plant_simulator "rehab/sim/emg rehab/sim/robot_sensors rehab/sim/truth $HB $PROBE" \
  "rehab/sim/robot_drive rehab/sim/stim_output rehab/session/state $PROBE"
identity sensor_gateway "rehab/emg/frames rehab/safety/events $HB $PROBE" "rehab/sim/emg $PROBE"
identity feature_service "rehab/emg/features rehab/emg/triggers rehab/emg/rest_calibration $HB $PROBE" \
  "rehab/emg/frames rehab/session/events rehab/session/state rehab/calibration/rest_request $PROBE"
identity fuzzy_inference "rehab/pain/estimate $HB $PROBE" \
  "rehab/emg/features rehab/robot/joint_state rehab/session/events $PROBE"
identity aan_coordinator \
  "rehab/robot/command rehab/stim/command rehab/session/state rehab/session/events rehab/session/outcome rehab/safety/events rehab/safety/estop rehab/calibration/rest_request rehab/session/calibration $HB $PROBE" \
  "rehab/robot/joint_state rehab/robot/status rehab/stim/status rehab/pain/estimate rehab/emg/triggers rehab/emg/rest_calibration rehab/safety/estop rehab/session/control $HB $PROBE"
identity robot_bridge "rehab/robot/joint_state rehab/robot/status rehab/safety/events rehab/sim/robot_drive $HB $PROBE" \
  "rehab/robot/command rehab/safety/estop rehab/sim/robot_sensors $PROBE"
identity stimulator_bridge "rehab/stim/status rehab/safety/events rehab/sim/stim_output $HB $PROBE" \
  "rehab/stim/command rehab/safety/estop rehab/session/calibration $PROBE"
identity session_recorder "$HB $PROBE" "$ALL"
identity therapist "rehab/session/control rehab/safety/estop" "$ALL"
identity monitor "" "$ALL"
for bed in $BED_MONITORS; do
  identity "monitor_$bed" "" "$ALL" "bed:$bed"
done

{ profiles_head; for p in $PROFILES_ALL; do cat "$p"; done; profiles_tail; } > "$OUT/profiles.xml"
for p in $PROFILES_ALL; do rm -f "$p"; done
rm -f "$OUT/ca.srl"
chmod 0644 "$OUT/ca.crt" "$OUT/governance.p7s" "$OUT/profiles.xml"
echo "DDS Security material in $OUT (CA: $OUT/ca.crt; identities:$(cd "$OUT" && for d in */; do printf ' %s' "${d%/}"; done))"
