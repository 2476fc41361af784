# One container per service + Redis. `docker compose up` on a GPU server (NVIDIA container toolkit).
# Models are read from ./models (read-only); artifacts live on a volume shared by the gateway and workers.
x-worker: &worker
  restart: unless-stopped
  depends_on: [redis]
  environment: &env
    GROW2_BROKER_URL: redis://redis:6379/0
    GROW2_ARTIFACTS_DIR: /data/artifacts
    HF_HUB_OFFLINE: "1"
  volumes:
    - artifacts:/data/artifacts
    - ./models:/models:ro

services:
  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]
    volumes: [redis:/data]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 10s

  gateway:
    build: {context: ., dockerfile: docker/gateway.Dockerfile}
    command: ["grow2", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    ports: ["8000:8000"]
    restart: unless-stopped
    depends_on: [redis]
    environment:
      <<: *env
      GROW2_API_KEYS: ${GROW2_API_KEYS:-}
      # No model settings here: the gateway learns what the workers can do from their heartbeats.
    volumes: [artifacts:/data/artifacts]
    healthcheck:
      test: ["CMD", "grow2", "healthcheck", "--url", "http://127.0.0.1:8000"]
      interval: 15s

  reasoner:
    <<: *worker
    build: {context: ., dockerfile: docker/reasoner.Dockerfile}
    command: ["grow2", "worker", "--queues", "reasoner", "--pool", "solo"]
    environment:
      <<: *env
      REASONER_BACKEND: ${REASONER_BACKEND:-qwen3vl}
      REASONER_MODEL_DIR: /models/Qwen3-VL-8B-Instruct
      REASONER_DEVICE: cuda
    deploy:
      resources:
        reservations:
          devices: [{driver: nvidia, count: 1, capabilities: [gpu]}]
    healthcheck:
      test: ["CMD", "grow2", "healthcheck", "--queue", "reasoner"]
      interval: 15s

  segmenter:
    <<: *worker
    build: {context: ., dockerfile: docker/segmenter.Dockerfile}
    command: ["grow2", "worker", "--queues", "segmenter", "--pool", "solo"]
    environment:
      <<: *env
      SEGMENTER_BACKEND: ${SEGMENTER_BACKEND:-sam3}
      SEGMENTER_MODEL_DIR: /models/sam3
      SEGMENTER_DEVICE: cuda
      # The box fallback's own VLM (never the reasoner's settings): e.g. SEGMENTER_VLM_BACKEND=openai with
      # SEGMENTER_VLM_URL / SEGMENTER_VLM_MODEL pointing at a vLLM server of Qwen3-VL (no second copy on
      # this GPU), or qwen3vl with SEGMENTER_VLM_MODEL_DIR (a second copy). none: no fallback.
      SEGMENTER_VLM_BACKEND: ${SEGMENTER_VLM_BACKEND:-none}
      SEGMENTER_VLM_URL: ${SEGMENTER_VLM_URL:-}
      SEGMENTER_VLM_MODEL: ${SEGMENTER_VLM_MODEL:-}
    deploy:
      resources:
        reservations:
          devices: [{driver: nvidia, count: 1, capabilities: [gpu]}]
    healthcheck:
      test: ["CMD", "grow2", "healthcheck", "--queue", "segmenter"]
      interval: 15s

  reconstructor:
    <<: *worker
    build: {context: ., dockerfile: docker/reconstructor.Dockerfile}
    command: ["grow2", "worker", "--queues", "reconstructor", "--pool", "solo"]
    environment:
      <<: *env
      RECONSTRUCTOR_BACKEND: ${RECONSTRUCTOR_BACKEND:-sam3d}
      RECONSTRUCTOR_SAM3D_CONFIG: /models/sam3d/pipeline.yaml
    deploy:
      resources:
        reservations:
          devices: [{driver: nvidia, count: 1, capabilities: [gpu]}]
    healthcheck:
      test: ["CMD", "grow2", "healthcheck", "--queue", "reconstructor"]
      interval: 15s

  grounder:
    <<: *worker
    build: {context: ., dockerfile: docker/grounder.Dockerfile}
    command: ["grow2", "worker", "--queues", "grounder", "--pool", "solo"]
    deploy: {replicas: 2}
    healthcheck:
      test: ["CMD", "grow2", "healthcheck", "--queue", "grounder"]
      interval: 15s

  planner:
    <<: *worker
    build: {context: ., dockerfile: docker/planner.Dockerfile}
    command: ["grow2", "worker", "--queues", "planner", "--pool", "solo"]
    deploy: {replicas: 2}
    healthcheck:
      test: ["CMD", "grow2", "healthcheck", "--queue", "planner"]
      interval: 15s

  simulator:
    <<: *worker
    build: {context: ., dockerfile: docker/simulator.Dockerfile}
    command: ["grow2", "worker", "--queues", "simulator", "--pool", "solo"]
    healthcheck:
      test: ["CMD", "grow2", "healthcheck", "--queue", "simulator"]
      interval: 15s

  flower:
    image: mher/flower:2.0
    command: ["celery", "--broker=redis://redis:6379/0", "flower", "--port=5555"]
    ports: ["5555:5555"]
    depends_on: [redis]

volumes:
  artifacts:
  redis:
