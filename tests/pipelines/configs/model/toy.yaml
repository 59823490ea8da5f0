_target_: tests.pipelines.toy_stage.ToyModule
hidden: 8
lr: 0.05
