"""Stage baselines: the best fixed set and the tuned oracle (context -> set), chosen on training routes.

Options: ``conf/baselines.yaml`` (the stage's section ``baselines:`` is ``conf/stage/baselines.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.baselines`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("baselines")()
