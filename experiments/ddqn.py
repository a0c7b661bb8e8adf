"""Stage ddqn: the DDQN tuner on NavEnv + the frozen world model.

Options: ``conf/ddqn.yaml`` (the stage's section ``ddqn:`` is ``conf/stage/ddqn.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.ddqn`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("ddqn")()
