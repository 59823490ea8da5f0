_target_: tests.pipelines.toy_stage.ToyData
n: 64
seed: ${seed}
