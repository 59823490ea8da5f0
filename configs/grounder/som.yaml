# NS-MAN parser + set-of-marks VLM grounder (Table 8): attribute steps asked of a VLM behind an
# OpenAI-compatible endpoint on the image with numbered marks; spatial steps by the SymbolicBackend.
#   python eval.py task=parser grounder=som grounder.base_url=http://127.0.0.1:8000/v1 grounder.model=gpt-4o
_target_: nsman.models.set_of_marks.VLMBackend
base_url: null
model: null
api_key_env: OPENAI_API_KEY # the key is read from this environment variable when set
timeout: 60
temperature: 0.0
max_tokens: 64
max_side: 1024              # the marked image is shrunk to this longer side before sending
dataset_dir: ${paths.dataset_dir}
spatial:
  _target_: nsman.dsl.backends.symbolic.SymbolicBackend
