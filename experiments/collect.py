"""Stage collect: random parameter switching in the crowded hospital -> <run>/dataset.

Options: ``conf/collect.yaml`` (the stage's section ``collect:`` is ``conf/stage/collect.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.collect`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("collect")()
