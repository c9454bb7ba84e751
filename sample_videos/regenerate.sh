#!/usr/bin/env bash
# Regenerate the committed sample session (sample_videos/session01) from its seed.
# Usage: bash sample_videos/regenerate.sh   (from the repository root, after scripts/setup.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
rm -rf sample_videos/session01
.venv/bin/trackkit sample sample_videos/session01 --seed 0 --throws 2 --preset sample

# calibrate it, so that `trackkit process sample_videos/session01` finds calibration/cameras.toml
.venv/bin/trackkit calibrate sample_videos/session01
du -sh sample_videos/session01
