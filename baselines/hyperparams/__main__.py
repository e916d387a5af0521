"""`python -m fluidgrip_env.baselines.hyperparams NAME` prints the path of the packaged RL Zoo
file NAME.yml (ppo, ppo_residual, sac, ...), for rl_zoo3's --conf-file from any folder."""

import sys
from importlib import resources


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    files = sorted(p.name[:-4] for p in resources.files(__package__).iterdir()
                   if p.name.endswith(".yml"))
    if len(argv) != 1 or argv[0] not in files:
        print(f"usage: python -m fluidgrip_env.baselines.hyperparams NAME, NAME one of "
              f"{', '.join(files)}", file=sys.stderr)
        return 2
    print(resources.files(__package__).joinpath(argv[0] + ".yml"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
