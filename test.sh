#!/usr/bin/env bash
# Set up .venv like ./aem (scripts/setup_env.sh), then run pytest from the repo root.
# Arguments go to pytest; with none it runs every test under tests/ (see pyproject.toml).
# Exits non-zero when a test fails and also when no test ran (pytest's exit code 5).
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=scripts/setup_env.sh
source "$here/scripts/setup_env.sh" || exit 1
cd "$AEM_ROOT" || exit 1
"$AEM_VENV/bin/python" -m pytest "$@"
status=$?
if [ "$status" -eq 5 ]; then
  echo "test.sh: pytest collected no tests (exit code 5): counted as a failure" >&2
fi
exit "$status"
