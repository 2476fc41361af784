"""Reasoner backends: an OpenAI-compatible chat endpoint (GPT-5.2, vLLM/SGLang serving Qwen3-VL); the
offline knowledge reasoner lives in ``services/reasoner/knowledge.py``."""
