#!/usr/bin/env bash
# Quick start 1: install what is missing, build, and run the main job — a simulated session of the
# whole system (seven services and the plant simulator as separate processes over DDS), with the
# therapist console at http://127.0.0.1:8080/ while it runs.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
# The console's users (first run only): a therapist and an observer, with random passwords kept in
# security/console_passwords.txt (readable by this user only).
if [ ! -f security/console_users.json ]; then
  mkdir -p -m 0700 security
  umask 077
  : > security/console_passwords.txt
  for who in therapist:therapist observer:observer; do
    name=${who%%:*}
    role=${who##*:}
    password=$(od -An -N12 -tx1 /dev/urandom | tr -d ' \n')
    printf '%s\n' "$password" | build/bin/console --add-user security/console_users.json "$name" --role "$role" > /dev/null
    printf '%s %s\n' "$name" "$password" >> security/console_passwords.txt
  done
fi
echo "Therapist console: http://127.0.0.1:8080/ (users and passwords: security/console_passwords.txt;"
echo "the launcher prints the address it took if 8080 is in use)"
exec build/bin/rehab launch deploy/single_host.json "$@"
