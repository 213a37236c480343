#!/usr/bin/env python3
"""Export a Hugging Face CLIP model into the folder tourlabel's open-vocabulary segmenter reads.

Needs internet once and: pip install torch transformers onnx
usage: python scripts/export_clip.py openai/clip-vit-base-patch16 ~/models/clip-vit-b16
then:  tourlabel segment TOUR --segmenter open-vocab --clip-model ~/models/clip-vit-b16

Writes (names follow the Hugging Face / optimum conventions; clip.toml can rename them):
  vision_model.onnx        pixel_values [1,3,224,224] -> last_hidden_state [1,1+14*14,768]
                           (all tokens, before post_layernorm, as CLIPVisionModel returns them)
  text_model.onnx          input_ids, attention_mask [1,77] int64 -> text_embeds [1,512]
                           (CLIPModel.get_text_features: pooled at end-of-text and projected)
  visual_projection.npy    [768,512] float32 = visual_projection.weight.T
  post_layernorm_weight.npy, post_layernorm_bias.npy   [768] float32
  vocab.json, merges.txt   the CLIP BPE tokenizer files
  clip.toml                sizes, mean/std, prompt template and background threshold
tourlabel applies post_layernorm + visual_projection to every patch token (dense CLIP,
MaskCLIP-style without its attention surgery) and compares with the prompt embeddings.
"""
import os
import sys

import numpy as np
import torch
from transformers import CLIPImageProcessor, CLIPModel, CLIPTokenizer


class Vision(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.vision = model.vision_model

    def forward(self, pixel_values):
        return self.vision(pixel_values=pixel_values).last_hidden_state


class Text(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, input_ids, attention_mask):
        return self.model.get_text_features(input_ids=input_ids, attention_mask=attention_mask)


def main():
    name, out = sys.argv[1], os.path.expanduser(sys.argv[2])
    os.makedirs(out, exist_ok=True)
    model = CLIPModel.from_pretrained(name).eval()
    CLIPTokenizer.from_pretrained(name).save_pretrained(out)
    proc = CLIPImageProcessor.from_pretrained(name)
    vc = model.config.vision_config
    size, patch = vc.image_size, vc.patch_size
    with torch.no_grad():
        torch.onnx.export(Vision(model), (torch.zeros(1, 3, size, size),), os.path.join(out, "vision_model.onnx"),
                          input_names=["pixel_values"], output_names=["last_hidden_state"], opset_version=17)
        ids = torch.full((1, 77), 49407, dtype=torch.long)
        torch.onnx.export(Text(model), (ids, torch.ones_like(ids)), os.path.join(out, "text_model.onnx"),
                          input_names=["input_ids", "attention_mask"], output_names=["text_embeds"], opset_version=17)
    f32 = lambda t: np.ascontiguousarray(t.detach().numpy().astype(np.float32))  # noqa: E731
    np.save(os.path.join(out, "visual_projection.npy"), f32(model.visual_projection.weight.T))
    np.save(os.path.join(out, "post_layernorm_weight.npy"), f32(model.vision_model.post_layernorm.weight))
    np.save(os.path.join(out, "post_layernorm_bias.npy"), f32(model.vision_model.post_layernorm.bias))
    with open(os.path.join(out, "clip.toml"), "w") as f:
        f.write(f'name = "clip-{name.split("/")[-1]}"\n\n[vision]\nsize = {size}\npatch = {patch}\n'
                f"mean = {list(map(float, proc.image_mean))}\nstd = {list(map(float, proc.image_std))}\n"
                f"layernorm_eps = {vc.layer_norm_eps}\n\n[text]\ncontext_length = 77\n\n"
                '[prompt]\ntemplate = "a photo of a {}."\nthreshold = 0.2\n')
    print("wrote", out)


if __name__ == "__main__":
    main()
