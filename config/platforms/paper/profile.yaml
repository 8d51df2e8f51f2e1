# Platform profile: the seed paper's laboratory rig (shared/seed/, section 3), as motioncue has
# flown it from the start. The linear model is the ADAMS export printed in the paper (read in
# mm, docs/model-units.md); the simulated plant is that linear model. The geometry is
# motioncue's reconstruction (docs/platform.md). It is config/'s own files: the defaults every
# other profile starts from (nothing here differs from them); the washout is the shared
# light-aircraft washout of config/washout/.
name: paper
description: the seed paper's laboratory rig (ADAMS linear model as printed, 12 V actuators)
plant: linear
platform: ../../platform.yaml
model: ../../platform_model.yaml
controller: ../../controller.yaml
washout: ../../washout/classical.yaml
perception: ../../perception.yaml
