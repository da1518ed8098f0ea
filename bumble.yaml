# yaml-language-server: $schema=schemas/manifest.schema.json
# The bundle manifest: defaults for `bumble run`, memory, VLM settings and the paper's variants.
defaults:
  robot: sim            # sim | ros2
  vlm: oracle           # oracle | openai:MODEL[@URL] | anthropic:MODEL | gemini:MODEL | replay:TRACE
  perception: sim       # sim | gsam@URL
  max_steps: 40
  seed: 1
  variant: bumble

memory:
  history_images: 3     # images of the last 3 steps go to stage 1; older steps as text
  history_steps: 30
  long_term: true
  top_k: 3
  dir: memory.d

vlm:
  max_attempts: 3       # an invalid answer is re-asked with the validation error, up to 3 times
  temperature: 0.0
  max_tokens: 1024
  image_max_side_px: 1024
  image_format: jpeg    # png: lossless but ~2.8 MB per camera-frame request with history
  image_detail: auto
  connect_timeout_secs: 10
  request_timeout_secs: 120
  max_retries: 4
  backoff_initial_secs: 1.0
  backoff_max_secs: 30.0
  concurrency: 4
  providers:
    openai: { api_key_env: OPENAI_API_KEY }
    anthropic: { api_key_env: ANTHROPIC_API_KEY }
    gemini: { api_key_env: GEMINI_API_KEY }
  # USD per million tokens (list prices; check your provider's current page)
  prices:
    gpt-4o: { input_per_mtok_usd: 2.5, output_per_mtok_usd: 10.0 }
    gpt-4o-2024-05-13: { input_per_mtok_usd: 5.0, output_per_mtok_usd: 15.0 }
    gpt-4o-mini: { input_per_mtok_usd: 0.15, output_per_mtok_usd: 0.6 }
    claude-3-5-sonnet-20240620: { input_per_mtok_usd: 3.0, output_per_mtok_usd: 15.0 }
    claude-3-haiku-20240307: { input_per_mtok_usd: 0.25, output_per_mtok_usd: 1.25 }
    claude-3-opus-20240229: { input_per_mtok_usd: 15.0, output_per_mtok_usd: 75.0 }
    gemini-1.5-pro: { input_per_mtok_usd: 1.25, output_per_mtok_usd: 5.0 }
    gemini-1.5-flash: { input_per_mtok_usd: 0.075, output_per_mtok_usd: 0.3 }

robot:
  footprint_radius_m: 0.3
  arm_reach_m: 0.7
  push_range_m: 3.0
  camera: { width_px: 640, height_px: 480, hfov_deg: 70, height_m: 1.2, tilt_deg: 20 }

variants:
  bumble:
    label: BUMBLE
    description: BUMBLE, full (images, Set-of-Mark, chain-of-thought, long-term memory)
  come:
    label: COME
    description: COME baseline (images and short-term memory, no long-term memory)
    long_term_memory: false
  inner_monologue:
    label: Inner Monologue
    description: Inner-Monologue baseline (a language scene description, no images, no long-term memory)
    images: false
    long_term_memory: false
  no_cot:
    label: BUMBLE w/o CoT
    description: BUMBLE without chain-of-thought
    chain_of_thought: false
  no_som:
    label: BUMBLE w/o SoM
    description: BUMBLE without Set-of-Mark (the VLM names the object; perception is re-queried)
    set_of_marks: false
