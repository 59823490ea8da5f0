"""The paper's baselines as plain nn.Modules: holistic VQA (SAN, RN, FiLM over a cached CNN feature map)
and the NS-VQA replica's parts (attribute classifiers, word-level seq2seq). docs/baselines.md describes
each as implemented and where it departs from the original code."""
