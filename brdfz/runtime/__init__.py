"""Runtime: ONNX Runtime encode/decode of the shipped model, latent refinement, mainNets. No torch."""
