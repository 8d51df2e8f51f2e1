# Platform profile: a full-size electric 6-DOF motion base of the 1000 kg class (Moog
# MB-E-6DOF/12/1000 geometry and data-sheet envelope, shared/reference/platforms.md), with
# the linear model built from its physical description and flown against its nonlinear
# dynamics. Where every number comes from: docs/platforms.md.
name: full-size
description: a 1000 kg-class electric motion base (Moog MB-E-6DOF/12/1000 geometry), nonlinear plant
plant: nonlinear
platform: platform.yaml
physics: physics.yaml
controller: controller.yaml
washout: washout.yaml
perception: perception.yaml
