# The LLM parser: python eval.py task=parser|vqa|freeform parser=llm parser.base_url=http://HOST:PORT/v1 parser.model=NAME
# Any OpenAI-compatible /chat/completions endpoint (vLLM, llama.cpp server, Ollama, OpenAI, ...). The key,
# if one is needed, is read from the environment variable named by api_key_env (never from the config).
# nsman/models/llm_parser.py explains the prompt, the example selection and the one retry.
_target_: nsman.models.llm_parser.LLMParser
base_url: http://127.0.0.1:8000/v1
model: ???                        # the endpoint's model name, e.g. qwen2.5-7b-instruct
api_key_env: OPENAI_API_KEY       # null: no Authorization header
examples: ${paths.dataset_dir}/questions/train.jsonl   # (query, program) examples: the training questions
k: 8                              # examples per prompt
select: nearest                   # nearest: k most word-overlapping examples per query; spread: one fixed set
pool_size: 512                    # examples drawn uniformly over templates from the file (null: all)
seed: ${seed}
temperature: 0.0
max_tokens: null                  # null: the endpoint's default
timeout: 60.0                     # seconds per request
max_retries: 1                    # re-asks with the type checker's / program parser's error
concurrency: 4                    # requests in flight during parse_batch
bind_words: false                 # true: arguments become the query's words of their span (as the trained binder writes them)
cache: true                       # one request per distinct query text (eval parses some twice)
