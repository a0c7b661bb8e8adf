"""Stage evaluate: Default, APPLD (+ oracle), random, fixed sets and PTDRL on paired routes.

Options: ``conf/evaluate.yaml`` (the stage's section ``evaluate:`` is ``conf/stage/evaluate.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.evaluate`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("evaluate")()
