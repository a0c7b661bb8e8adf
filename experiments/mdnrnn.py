"""Stage mdnrnn: the MDN-RNN on VAE latents of the collected cost-maps (cached as latents.pt).

Options: ``conf/mdnrnn.yaml`` (the stage's section ``mdnrnn:`` is ``conf/stage/mdnrnn.yaml``; the inputs and
examples are listed there). See :mod:`ptdrl.stages.mdnrnn`.
"""

from stage_main import stage_main

if __name__ == "__main__":
    stage_main("mdnrnn")()
