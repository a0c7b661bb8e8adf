"""Stage appld: APPLD's lidar-scan -> context classifier (open, corridor, curve, obstacles),

Options: ``conf/appld.yaml`` (the stage's section ``appld:`` is ``conf/stage/appld.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.appld`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("appld")()
