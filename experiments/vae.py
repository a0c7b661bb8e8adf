"""Stage vae: the ConvVAE on the collected cost-maps (World Models' objective).

Options: ``conf/vae.yaml`` (the stage's section ``vae:`` is ``conf/stage/vae.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.vae`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("vae")()
