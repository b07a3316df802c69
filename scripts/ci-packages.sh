#!/usr/bin/env bash
# The Debian packages the service tests need (local SLURM and PostgreSQL); installs only what is missing.
set -euo pipefail
PACKAGES=(munge slurmctld slurmd slurm-client postgresql)
missing=()
for pkg in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ ${#missing[@]} -eq 0 ]; then
    echo "ci-packages: all installed (${PACKAGES[*]})"
    exit 0
fi
[ "$(id -u)" = 0 ] || { echo "ci-packages: missing ${missing[*]}; installing needs root" >&2; exit 1; }
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "ci-packages: installed ${missing[*]}"
