#!/usr/bin/env bash
# Times an older commit's code and this checkout's side by side, alternating, in one run:
#   bash scripts/bench-side-by-side.sh OLD_COMMIT [TARGET ...]     (targets: rtg bench's, default train traverse plan)
# The old commit is checked out in a temporary worktree and imported ahead of the installed
# package (a folder of links laid out as the installed package is), with this venv's packages.
# The old commit must have the targets (rtg bench train exists from 83518f7 on). NEW_ARGS, if
# set, is added to this checkout's commands only, for flags the old code lacks, e.g.
#   NEW_ARGS="--vector-sizes none" bash scripts/bench-side-by-side.sh eff3a8f reconfig
# and OLD_ARGS to the old commit's, for flags both have:
#   OLD_ARGS="--vector-sizes none" NEW_ARGS="--vector-sizes none" bash scripts/bench-side-by-side.sh 90b1847 reconfig
set -euo pipefail
old=${1:?usage: bench-side-by-side.sh OLD_COMMIT [TARGET ...]}
shift
if [ $# -eq 0 ]; then set -- train traverse plan; fi
targets=("$@")
repo=$(git rev-parse --show-toplevel)
work=$(mktemp -d)
trap 'git -C "$repo" worktree remove --force "$work/tree" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git -C "$repo" worktree add -q --detach "$work/tree" "$old"
mkdir -p "$work/pkg/rough_terrain_gym"
ln -s "$work/tree/src/rough_terrain_gym/__init__.py" "$work/pkg/rough_terrain_gym/__init__.py"
for part in envs agents planners configs; do ln -s "$work/tree/$part" "$work/pkg/rough_terrain_gym/$part"; done
PYTHONPATH="$work/pkg" python -c "import rough_terrain_gym.envs as e, sys; sys.exit(0 if '$work' in e.__file__ else 'old code not imported')"
for target in "${targets[@]}"; do
  for round in 1 2; do
    echo "old $old $target $round: $(PYTHONPATH="$work/pkg" python -m rough_terrain_gym.agents.cli bench "$target" ${OLD_ARGS:-} --json)"
    echo "new $(git -C "$repo" rev-parse --short HEAD) $target $round: $(python -m rough_terrain_gym.agents.cli bench "$target" ${NEW_ARGS:-} --json)"
  done
done
