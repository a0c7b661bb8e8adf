"""Stage applr: the APPLR-style continuous baseline (TD3) on NavEnv + the frozen world model.

Options: ``conf/applr.yaml`` (the stage's section ``applr:`` is ``conf/stage/applr.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.applr`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("applr")()
