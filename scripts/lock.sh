#!/usr/bin/env bash
# Regenerate requirements/constraints.txt (the full transitive lock) from ros.txt + stack.txt.
# Resolves with pip's --dry-run --report in a scratch venv, so the lock holds only real
# distributions (not the ~30 fake dist-infos that the ROS wheels ship inside themselves).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
"${PYTHON:-python3}" -m venv "$TMP/venv"
"$TMP/venv/bin/python" -m pip install -q --dry-run --ignore-installed --report "$TMP/r.json" \
  -r "$ROOT/requirements/ros.txt" -r "$ROOT/requirements/stack.txt" \
  -c "$ROOT/requirements/ros-constraints.txt"
"$TMP/venv/bin/python" - "$TMP/r.json" "$ROOT/requirements/constraints.txt" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
items = sorted((i['metadata']['name'].lower(), i['metadata']['version']) for i in r['install'])
with open(sys.argv[2], 'w') as f:
    f.write('# Full transitive lock of ros.txt + stack.txt, resolved by pip (--dry-run --report) on\n'
            '# Debian 12 / CPython 3.11 / x86_64. Regenerate with: scripts/lock.sh\n')
    f.writelines(f'{n}=={v}\n' for n, v in items)
print(f'{len(items)} pins -> {sys.argv[2]}')
PY
