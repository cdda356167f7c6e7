"""Tiny randomly initialised transformers models and processors, built in code offline and saved to a dir.

They exercise the production loaders and the real model code end to end; their outputs are meaningless.
"""

from __future__ import annotations

from pathlib import Path

WORDS = [
    "mug", "cup", "tv", "remote", "kitchen", "bedroom", "living", "room", "chair", "sofa", "alarm", "clock",
    "is", "there", "a", "in", "the", "highlighted", "region", "image", "answer", "yes", "no", "or", "red",
    "small", "question", "photo", "of", "Yes", "No", "Is", "Question", "Answer",
]  # fmt: skip


def _seed() -> None:
    """Random weights, but the same ones every run: the tests must not be flaky."""
    import torch

    torch.manual_seed(0)


def wordpiece_tokenizer(tmp: Path):
    """A BERT WordPiece tokenizer keeping BERT's ids for [CLS] 101, [SEP] 102, '.' 1012 and '?' 1029,
    which GroundingDINO's phrase splitting relies on."""
    from transformers import BertTokenizer

    vocab = ["[PAD]"] + [f"[unused{i}]" for i in range(99)] + ["[UNK]", "[CLS]", "[SEP]", "[MASK]"]
    vocab += [f"[unused{i}]" for i in range(len(vocab), 1012)] + ["."]
    vocab += [f"[unused{i}]" for i in range(len(vocab), 1029)] + ["?", ":", ","]
    vocab += [w for w in dict.fromkeys(w.lower() for w in WORDS) if w not in vocab]
    tmp.mkdir(parents=True, exist_ok=True)
    path = tmp / "wordpiece-vocab.txt"
    path.write_text("\n".join(vocab) + "\n")
    return BertTokenizer(str(path))


def build_grounding_dino(out: Path) -> Path:
    _seed()
    from transformers import (
        BertConfig,
        GroundingDinoConfig,
        GroundingDinoForObjectDetection,
        GroundingDinoImageProcessorPil,
        GroundingDinoProcessor,
        SwinConfig,
    )

    tok = wordpiece_tokenizer(out / "_tok")
    proc = GroundingDinoProcessor(
        image_processor=GroundingDinoImageProcessorPil(size={"shortest_edge": 64, "longest_edge": 96}),
        tokenizer=tok,
    )
    swin = SwinConfig(
        image_size=64,
        patch_size=4,
        embed_dim=8,
        depths=[1, 1, 1, 1],
        num_heads=[1, 1, 1, 1],
        window_size=4,
        out_features=["stage2", "stage3", "stage4"],
    )
    bert = BertConfig(
        vocab_size=len(tok),
        hidden_size=16,
        num_hidden_layers=1,
        num_attention_heads=2,
        intermediate_size=32,
        max_position_embeddings=64,
    )
    cfg = GroundingDinoConfig(
        backbone_config=swin,
        text_config=bert,
        d_model=32,
        num_queries=30,
        encoder_layers=1,
        decoder_layers=2,
        encoder_ffn_dim=32,
        decoder_ffn_dim=32,
        encoder_attention_heads=2,
        decoder_attention_heads=2,
        num_feature_levels=3,
        encoder_n_points=2,
        decoder_n_points=2,
        max_text_len=64,
    )  # fmt: skip  (decoder_layers=1 raises a tied-weights error)
    GroundingDinoForObjectDetection(cfg).eval().save_pretrained(out)
    proc.save_pretrained(out)
    return out


def _char_bpe(
    words: list[str], prefix: str, specials: dict[str, int]
) -> tuple[dict[str, int], list[tuple[str, str]]]:
    """A BPE vocabulary in which every word (with its word-start ``prefix``) is one token."""
    vocab = dict(specials)
    vocab.setdefault(prefix, len(vocab))
    merges: list[tuple[str, str]] = []
    for ch in sorted(set("".join(words)) | set("?.:,")):
        vocab.setdefault(ch, len(vocab))
    for w in words:
        cur = prefix
        for ch in w:
            if cur + ch not in vocab:
                vocab[cur + ch] = len(vocab)
                merges.append((cur, ch))
            cur += ch
    return vocab, merges


def build_owlv2(out: Path) -> Path:
    _seed()
    from transformers import (
        CLIPTokenizer,
        Owlv2Config,
        Owlv2ForObjectDetection,
        Owlv2ImageProcessorPil,
        Owlv2Processor,
        Owlv2TextConfig,
        Owlv2VisionConfig,
    )

    specials = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    words = [w.lower() + "</w>" for w in WORDS]
    vocab: dict[str, int] = dict(specials)
    merges: list[tuple[str, str]] = []
    for ch in sorted(set("".join(WORDS).lower()) | set("?.:,")):
        vocab.setdefault(ch, len(vocab))
        vocab.setdefault(ch + "</w>", len(vocab))
    for w in words:
        word = w[: -len("</w>")]
        cur = word[0]
        for i, ch in enumerate(word[1:], start=1):
            nxt = cur + ch + ("</w>" if i == len(word) - 1 else "")
            piece = ch + ("</w>" if i == len(word) - 1 else "")
            if nxt not in vocab:
                vocab[nxt] = len(vocab)
                merges.append((cur, piece))
            cur = nxt
    tok = CLIPTokenizer(vocab=vocab, merges=merges)
    proc = Owlv2Processor(
        image_processor=Owlv2ImageProcessorPil(size={"height": 64, "width": 64}), tokenizer=tok
    )
    text = Owlv2TextConfig(
        vocab_size=len(vocab),
        hidden_size=16,
        intermediate_size=32,
        num_hidden_layers=1,
        num_attention_heads=2,
        max_position_embeddings=16,
        bos_token_id=0,
        eos_token_id=1,
        pad_token_id=1,
    )
    vision = Owlv2VisionConfig(
        hidden_size=16,
        intermediate_size=32,
        num_hidden_layers=1,
        num_attention_heads=2,
        image_size=64,
        patch_size=16,
    )
    cfg = Owlv2Config(text_config=text.to_dict(), vision_config=vision.to_dict(), projection_dim=16)
    Owlv2ForObjectDetection(cfg).eval().save_pretrained(out)
    proc.save_pretrained(out)
    return out


def _llama_tokenizer():
    from transformers import LlamaTokenizer

    vocab, merges = _char_bpe(WORDS, "\u2581", {"<unk>": 0, "<s>": 1, "</s>": 2})
    tok = LlamaTokenizer(vocab=vocab, merges=merges)
    tok.pad_token = "</s>"
    return tok


def _t5_tokenizer():
    from transformers import T5Tokenizer

    pieces = [("<pad>", 0.0), ("</s>", 0.0), ("<unk>", 0.0)]
    pieces += [("\u2581" + w, -1.0) for w in WORDS]
    pieces += [(ch, -5.0) for ch in "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ?.:,"] + [
        ("\u2581", -2.0)
    ]
    return T5Tokenizer(vocab=pieces, extra_ids=0)


def build_instructblip(out: Path, language_model: str = "t5") -> Path:
    _seed()
    from transformers import (
        BlipImageProcessorPil,
        InstructBlipConfig,
        InstructBlipForConditionalGeneration,
        InstructBlipProcessor,
        InstructBlipQFormerConfig,
        InstructBlipVisionConfig,
        LlamaConfig,
        T5Config,
    )

    qtok = wordpiece_tokenizer(out / "_qtok")
    tok = _t5_tokenizer() if language_model == "t5" else _llama_tokenizer()
    proc = InstructBlipProcessor(
        image_processor=BlipImageProcessorPil(size={"height": 32, "width": 32}),
        tokenizer=tok,
        qformer_tokenizer=qtok,
        num_query_tokens=4,
    )
    image_token = proc.tokenizer.convert_tokens_to_ids("<image>")
    n_vocab = len(proc.tokenizer)  # after the processor added <image>
    if language_model == "t5":
        text = T5Config(
            vocab_size=n_vocab,
            d_model=16,
            d_kv=8,
            d_ff=32,
            num_layers=1,
            num_decoder_layers=1,
            num_heads=2,
            decoder_start_token_id=0,
            pad_token_id=0,
            eos_token_id=1,
        )
    else:
        text = LlamaConfig(
            vocab_size=n_vocab,
            hidden_size=16,
            intermediate_size=32,
            num_hidden_layers=1,
            num_attention_heads=2,
            num_key_value_heads=2,
            max_position_embeddings=128,
            bos_token_id=1,
            eos_token_id=2,
            pad_token_id=2,
        )
    cfg = InstructBlipConfig(
        vision_config=InstructBlipVisionConfig(
            hidden_size=16,
            intermediate_size=32,
            num_hidden_layers=1,
            num_attention_heads=2,
            image_size=32,
            patch_size=8,
        ),
        qformer_config=InstructBlipQFormerConfig(
            vocab_size=len(qtok),
            hidden_size=16,
            num_hidden_layers=1,
            num_attention_heads=2,
            intermediate_size=32,
            encoder_hidden_size=16,
            max_position_embeddings=64,
        ),
        text_config=text,
        num_query_tokens=4,
        image_token_index=image_token,
    )
    InstructBlipForConditionalGeneration(cfg).eval().save_pretrained(out)
    proc.save_pretrained(out)
    return out


def build_blip2(out: Path) -> Path:
    _seed()
    from transformers import (
        Blip2Config,
        Blip2ForConditionalGeneration,
        Blip2Processor,
        Blip2QFormerConfig,
        Blip2VisionConfig,
        BlipImageProcessorPil,
        OPTConfig,
    )

    proc = Blip2Processor(
        image_processor=BlipImageProcessorPil(size={"height": 32, "width": 32}),
        tokenizer=_llama_tokenizer(),
        num_query_tokens=4,
    )
    image_token = proc.tokenizer.convert_tokens_to_ids("<image>")
    text = OPTConfig(
        vocab_size=len(proc.tokenizer),
        hidden_size=16,
        ffn_dim=32,
        num_hidden_layers=1,
        num_attention_heads=2,
        max_position_embeddings=128,
        word_embed_proj_dim=16,
        bos_token_id=1,
        eos_token_id=2,
        pad_token_id=2,
    )
    cfg = Blip2Config(
        vision_config=Blip2VisionConfig(
            hidden_size=16,
            intermediate_size=32,
            num_hidden_layers=1,
            num_attention_heads=2,
            image_size=32,
            patch_size=8,
        ),
        qformer_config=Blip2QFormerConfig(
            vocab_size=64,
            hidden_size=16,
            num_hidden_layers=1,
            num_attention_heads=2,
            intermediate_size=32,
            encoder_hidden_size=16,
            max_position_embeddings=64,
        ),
        text_config=text,
        num_query_tokens=4,
        image_token_index=image_token,
    )
    Blip2ForConditionalGeneration(cfg).eval().save_pretrained(out)
    proc.save_pretrained(out)
    return out
