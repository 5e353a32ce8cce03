"""EmbodiedLM: a small PaLM-E-style multimodal decoder (model, tokenizer, features)."""
