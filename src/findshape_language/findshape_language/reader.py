"""The reader: instruction text -> a ``Reading`` (a task, or a refusal with its reason).

    reader = Reader.load()                  # shipped weights, bundled MiniLM encoder
    reader.read("Team, grab every red box and the blue balls too").words
    -> 'collecting: blue balls, red boxes'

The one path from text to task, used by the language node, evaluation, training and the
benchmark:

    text --normalize_instruction--> words (lexicon.words) --encoder (frozen transformer)-->
    word states --+ lexicon hints --> WordTagger (attention layer -> tag per word) -->
    compose (tags -> kinds or refusal) --> Reading

``WordTagger`` is trained with supervision on a generated corpus (``corpus.py``,
``train_reader.py``); the composer is fixed set algebra (``compose.py``). A reading is
refused, never guessed, when a word's second most likely tag would change the task
(``ambiguity``), so an unsure reading is a refusal that names the word.
"""

from __future__ import annotations

import json
import math
import threading
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from findshape_sim.reading import KINDS, Reading

from . import lexicon as lx
from .compose import NOTHING_LEFT, Composition, compose
from .encoder import TextEncoder
from .text import InstructionTextError, normalize_instruction

SHIPPED_DIR = Path(__file__).resolve().parent / "data" / "reader"
MAX_WORDS = 120


class WordTagger(nn.Module):
    """(B, W, D) word states + (B, W, H) lexicon hints -> (B, W, len(TAGS)) tag logits: a
    projection, one self-attention layer over the sentence's words, a linear read-out."""

    def __init__(self, embed_dim: int, hidden: int = 128, heads: int = 4, layers: int = 1):
        super().__init__()
        self.embed_dim, self.hidden, self.heads, self.layers = embed_dim, hidden, heads, layers
        self.proj = nn.Sequential(nn.Linear(embed_dim + lx.HINT_FEATURES, hidden), nn.GELU())
        layer = nn.TransformerEncoderLayer(hidden, heads, 2 * hidden, dropout=0.1,
                                           batch_first=True, norm_first=True)  # fmt: skip
        self.context = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.out = nn.Linear(hidden, len(lx.TAGS))

    def forward(self, states: torch.Tensor, hints: torch.Tensor, mask: torch.Tensor):
        """``mask`` (B, W) True on real words."""
        x = self.proj(torch.cat([states, hints], dim=-1))
        x = self.context(x, src_key_padding_mask=~mask)
        return self.out(x)

    def config_dict(self) -> dict:
        return {"embed_dim": self.embed_dim, "hidden": self.hidden, "heads": self.heads,
                "layers": self.layers, "tags": list(lx.TAGS),
                "hint_classes": list(lx.HINT_CLASSES)}  # fmt: skip


class TaggerEnsemble(nn.Module):
    """Taggers trained from different seeds on one corpus, read as one: their mean tag
    probability. One seed's unsure spots (0.25 NEG on the 'the' of "collect the balls")
    are seldom another's, so the ambiguity guard refuses fewer plain sentences.

    In inference the members run as one batched computation over their stacked weights
    (``_fused``): the same arithmetic as each member's modules, one matmul per step for
    all members, which on one thread costs about what one member's modules cost."""

    def __init__(self, members: Sequence[WordTagger]):
        super().__init__()
        self.members = nn.ModuleList(members)
        self.embed_dim = members[0].embed_dim
        self._stack: dict | None = None

    def train(self, mode: bool = True) -> TaggerEnsemble:
        self._stack = None  # weights may change while training or be loaded after
        return super().train(mode)

    def forward(self, states: torch.Tensor, hints: torch.Tensor, mask: torch.Tensor):
        """Logits whose softmax is the members' mean probability."""
        if self.training or torch.is_grad_enabled():
            logits = torch.stack([m(states, hints, mask) for m in self.members])
        else:
            logits = self._fused(torch.cat([states, hints], dim=-1), mask)
        return torch.logsumexp(logits.log_softmax(-1), 0) - math.log(len(self.members))

    def _stacked(self) -> dict:
        """Per step, (weight (M, in, out), bias (M, out)) over the members."""
        if self._stack is None:

            def st(mods: list, name: str) -> tuple[torch.Tensor, torch.Tensor]:
                got = [m.get_submodule(name) for m in mods]
                if isinstance(got[0], nn.MultiheadAttention):
                    pairs = [(g.in_proj_weight.t(), g.in_proj_bias) for g in got]
                elif isinstance(got[0], nn.LayerNorm):
                    pairs = [(g.weight, g.bias) for g in got]
                else:
                    pairs = [(g.weight.t(), g.bias) for g in got]
                return tuple(torch.stack([p[i].detach() for p in pairs]) for i in (0, 1))

            ms = list(self.members)
            layers = []
            for i in range(len(ms[0].context.layers)):
                ls = [m.context.layers[i] for m in ms]
                names = ("norm1", "self_attn", "self_attn.out_proj", "norm2", "linear1", "linear2")
                layers.append({**{n: st(ls, n) for n in names}, "eps": ls[0].norm1.eps})
            self._stack = {"proj": st(ms, "proj.0"), "out": st(ms, "out"), "layers": layers}
        return self._stack

    def _fused(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(B, W, F) features -> (M, B, W, T) logits of every member at once."""
        w = self._stacked()
        n_members, (b, n, _) = len(self.members), x.shape
        heads = self.members[0].heads

        def lin(h: torch.Tensor, wb: tuple) -> torch.Tensor:  # (M, R, in) -> (M, R, out)
            return torch.baddbmm(wb[1][:, None, :], h, wb[0])

        def norm(h: torch.Tensor, wb: tuple, eps: float) -> torch.Tensor:
            h = nn.functional.layer_norm(h, h.shape[-1:], eps=eps)
            return h * wb[0][:, None, :] + wb[1][:, None, :]

        flat = x.reshape(1, b * n, -1).expand(n_members, -1, -1)
        h = nn.functional.gelu(lin(flat, w["proj"]))
        keep = mask[:, None, None, :].repeat(n_members, 1, 1, 1)  # (M*B, 1, 1, W)
        for layer in w["layers"]:
            q, k, v = lin(norm(h, layer["norm1"], layer["eps"]), layer["self_attn"]).chunk(3, -1)
            d = q.shape[-1] // heads
            q, k, v = (t.reshape(n_members * b, n, heads, d).transpose(1, 2) for t in (q, k, v))
            a = nn.functional.scaled_dot_product_attention(q, k, v, attn_mask=keep)
            h = h + lin(a.transpose(1, 2).reshape(n_members, b * n, -1),
                        layer["self_attn.out_proj"])  # fmt: skip
            f = nn.functional.relu(lin(norm(h, layer["norm2"], layer["eps"]), layer["linear1"]))
            h = h + lin(f, layer["linear2"])
        return lin(h, w["out"]).reshape(n_members, b, n, -1)

    def config_dict(self) -> dict:
        return {**self.members[0].config_dict(), "members": len(self.members)}


def word_states(encoder: TextEncoder, sentences: Sequence[Sequence[str]]) -> list[torch.Tensor]:
    """Per sentence, (W, D): the encoder's last hidden states averaged over each word's
    pieces. Refuses (InstructionTextError) sentences over the encoder's token limit."""
    batch = encoder.tokenizer([list(s) for s in sentences], is_split_into_words=True,
                              padding=True, truncation=False, return_tensors="pt")  # fmt: skip
    n_tokens = batch["attention_mask"].sum(1)
    for n in n_tokens.tolist():
        if n > encoder.max_tokens:
            raise InstructionTextError(
                f"instruction is too long: {n} tokens; the limit is {encoder.max_tokens} tokens"
            )
    inputs = {k: batch[k].to(encoder.device) for k in ("input_ids", "attention_mask")}
    if "token_type_ids" in batch and encoder._accepts_token_types:
        inputs["token_type_ids"] = batch["token_type_ids"].to(encoder.device)
    hidden = encoder.frozen_forward(inputs).float()
    out = []
    for i, s in enumerate(sentences):
        ids = batch.word_ids(i)
        index = torch.tensor([-1 if w is None else w for w in ids])
        keep = index >= 0
        h = hidden[i, : len(ids)][keep]
        idx = index[keep]
        sums = torch.zeros(len(s), h.shape[1]).index_add_(0, idx, h)
        counts = torch.zeros(len(s)).index_add_(0, idx, torch.ones(len(idx))).clamp_min(1)
        out.append(sums / counts[:, None])
    return out


def pad(rows: Sequence[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """(W_i, F) tensors -> (B, W, F) zero-padded and (B, W) mask."""
    width = max(len(r) for r in rows)
    out = torch.zeros(len(rows), width, rows[0].shape[-1])
    mask = torch.zeros(len(rows), width, dtype=torch.bool)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
        mask[i, : len(r)] = True
    return out, mask


_OBJECT_TAGS = (*lx.SHAPE_TAGS, "THING", "ONES")


# The share of the guard a word the lexicon does not list needs for its second tag to be a
# doubt: an unknown word is less to be trusted than a known one.
UNLISTED_DOUBT = 0.5


def decide(
    words: Sequence[str], probs: np.ndarray, ambiguity: float, unlisted: Sequence[bool] = ()
) -> tuple[Composition, float]:
    """Tags from per-word probabilities (W, len(TAGS)) -> (composition, confidence).

    Refused, naming the word, when a word's second tag has probability >= ``ambiguity``
    (for a word the lexicon does not list, ``unlisted``: >= a tenth of it) and would
    change the composition, or when a word the lexicon does not list and the tagger reads
    as nothing stands where a colour would ("the vermilion balls", "balls that are
    vermilion"), or is read as "any shape": either would silently widen the task."""
    order = np.argsort(-probs, axis=1)
    tags = _polite_asks_said(words, [lx.TAGS[i] for i in order[:, 0]])
    tags = _choices_said(words, tags)
    best = compose(words, tags)
    if best.refusal == NOTHING_LEFT:
        tags, best = _just_after_a_negation(words, tags, best)
    confidence = float(probs[np.arange(len(words)), order[:, 0]].min()) if len(words) else 1.0
    unlisted = list(unlisted) or [False] * len(words)

    def unsure(w: int) -> tuple[Composition, float]:
        return Composition(refusal=f"I'm not sure what '{words[w]}' means here; please "
                           "rephrase"), confidence  # fmt: skip

    def unknown(named: str) -> tuple[Composition, float]:
        return Composition(refusal=f"I don't know {named} here: this world's objects are "
                           "red, blue, green and yellow balls and boxes"), confidence  # fmt: skip

    if best.refused:
        return best, confidence
    widening = _widening_thing(words, tags, best)
    if widening is not None:
        return unsure(widening)
    meant = [w for w in range(len(words)) if tags[w] != "O"]
    if meant and all(unlisted[w] for w in meant):
        # nothing the reading rests on is a word the lexicon knows ("flarb the zibble
        # quox" read as boxes): a guess, however sure the tagger is
        return unknown(", ".join(repr(words[w]) for w in meant))
    known_as, spans = lx.hints(words), lx.phrase_lengths(words)
    for w in range(len(words)):
        after = tags[w + 1] if w + 1 < len(tags) else ""
        if _near_a_colour(words[w], known_as[w], after):
            # "the bloo balls": one edit from the filler "blood", two from "blue"; read as
            # nothing it would widen the task to every colour
            return unknown(f"'{words[w]}'")
        if _colour_said_as_nothing(words, tags, known_as, w, best):
            # "the read balls", "yello crates": a colour's typo read as nothing widens the
            # task to every colour
            return unsure(w)
        if unlisted[w] and tags[w] == "THING" and words[w].isalpha():
            # "objects", "things", "stuff"... are all listed: an unlisted noun read as "any
            # shape" is a guess that would widen the task to both shapes
            return Composition(refusal=f"I don't know '{words[w]}': this world has balls "
                               "and boxes"), confidence  # fmt: skip
        sure = probs[w, order[w, 0]] >= 0.9
        if unlisted[w] and tags[w] in (*lx.COLOR_TAGS, *lx.SHAPE_TAGS) and not sure:
            # a word the lexicon does not list, read as a colour or a shape without much
            # confidence ("collected" once read as BOX): a guess that would change the task
            return unknown(f"'{words[w]}'")
        if unlisted[w] and tags[w] == "O" and words[w].isalpha():
            before = next((t for t in reversed(tags[:w]) if t != "O"), "")
            if after in _OBJECT_TAGS or after in lx.COLOR_TAGS or before == "REL":
                return unknown(f"'{words[w]}'")
        if tags[w] == "UNDO" == known_as[w][0] and spans[w] >= 2:
            continue  # a listed saying read as listed: "no wait", "scratch that"
        alt = order[w, 1]
        if probs[w, alt] < (ambiguity * UNLISTED_DOUBT if unlisted[w] else ambiguity):
            continue
        if _list_label(words, tags, w) or _bracketed_label(words, w):
            continue  # "1. blue balls 2. green boxes": the 2 numbers an item, not a count
        if lx.TAGS[alt] == "Q" and _polite_ask(words, tags, w):
            continue  # "Can you get each box?": a request put as a question
        other = list(tags)
        other[w] = lx.TAGS[alt]
        if compose(words, other) != best:
            return unsure(w)
    return best, confidence


def _widening_thing(words: Sequence[str], tags: Sequence[str], best: Composition) -> int | None:
    """The word of "any thing" that alone made a task of every kind out of a sentence that
    names fewer ("grab the yellow stuff, whatever shape", "three kinds of objects picked
    up: blue balls, ..."): talk read as "everything" would widen the task silently."""
    if len(best.kinds) != len(KINDS):
        return None
    w = 0
    while w < len(tags):
        end = w
        while end < len(tags) and tags[end] == "THING":
            end += 1  # a run of them is one phrase: "whatever shape", "all things"
        if end > w:
            without = compose(words, [*tags[:w], *["O"] * (end - w), *tags[end:]])
            if not without.refused and len(without.kinds) < len(KINDS):
                return w
        w = max(end, w + 1)
    return None


def _bracketed_label(words: Sequence[str], w: int) -> bool:
    """``w`` is part of a list item's label in brackets: "(a) red balls (b) blue boxes",
    "(2)", "(iii)": a letter, a number or a roman numeral between "(" and ")"."""
    for start in (w, w - 1, w - 2):
        if start < 0 or start + 2 >= len(words):
            continue
        label = words[start + 1]
        if (
            words[start] == "("
            and words[start + 2] == ")"
            and label.isalnum()
            and (label.isdigit() or len(label) == 1 or set(label) <= set("ivx"))
        ):
            return True
    return False


# Choices by size, place or nearness: never context (unlike "half" in "half past two").
_CHOICE_WORDS = frozenset(lx.SELECTOR_WORDS) - {"half", "few", "some of", "a few"}
_BREAKS = (",", ";", ":", "-")  # what may stand before the "just" of "skip X, just Y"
_MODALS = ("can", "could", "would", "will")
_ADDRESSED = ("you", "u", "ya", "y'all", "yall", "everyone", "somebody", "someone")


def _polite_ask(words: Sequence[str], tags: Sequence[str], w: int) -> bool:
    """The word at ``w`` is the "can you" / "could you" of a request whose verb follows
    within three words ("can you get each box?", "could you all please grab ..."); a
    question about the world ("can you see ...") has no collecting verb there."""
    m = w if words[w] in _MODALS else w - 1
    if m < 0 or words[m] not in _MODALS or m + 1 >= len(words) or words[m + 1] not in _ADDRESSED:
        return False
    return "POS" in tags[m + 2 : m + 5] and "Q" not in tags[m + 2 : m + 5]


def _choices_said(words: Sequence[str], tags: list[str]) -> list[str]:
    """``tags`` with choices the composer refuses (UNK) where the tagger read them as
    nothing: "something" (one object, whichever: "pick something up, anything" was every
    kind) however it is tagged, and a word the lexicon lists alone as a choice by size,
    place or nearness ("grab some stuff, whatever's closest" was every kind)."""
    listed = lx.hints(words)
    return [
        "UNK" if w == "something" or (t == "O" and hint == "UNK" and w in _CHOICE_WORDS) else t
        for w, t, (hint, _) in zip(words, tags, listed, strict=True)
    ]


def _polite_asks_said(words: Sequence[str], tags: list[str]) -> list[str]:
    """``tags`` with the "can you" of a request ("Can you get each box?") read as nothing
    where the tagger read it as a question: a request put politely asks no question."""
    for w, tag in enumerate(tags):
        if tag == "Q" and words[w] in _MODALS and _polite_ask(words, tags, w):
            tags[w] = "O"
            if tags[w + 1] == "Q":
                tags[w + 1] = "O"
    return tags


def _just_after_a_negation(
    words: Sequence[str], tags: list[str], best: Composition
) -> tuple[list[str], Composition]:
    """(tags, composition) with the "just" / "only" after a separator read as starting what
    to collect, where reading it as nothing left nothing to collect ("skip the balls, just
    the boxes", "No balls, just boxes."): the one reading that asks for something."""
    turned = list(tags)
    for w, tag in enumerate(tags):
        if tag != "O" or not w or words[w] not in ("just", "only") or words[w - 1] not in _BREAKS:
            continue
        end = next((e for e in range(w + 1, len(words)) if words[e] in (*_BREAKS, ".")), len(words))
        if any(t in lx.SHAPE_TAGS for t in tags[w + 1 : end]):
            turned[w] = "POS"  # a bare colour ("just green") might mean the shape said before
    if turned == tags:
        return tags, best
    read = compose(words, turned)
    return (turned, read) if not read.refused else (tags, best)


def _list_label(words: Sequence[str], tags: Sequence[str], w: int) -> bool:
    """A number that labels a list item: "1." or "2)" at the start, after punctuation or
    after the last item's noun, with the item after it."""
    if not words[w].isdigit() or w + 2 >= len(words) or words[w + 1] not in (".", ")"):
        return False
    before = words[w - 1] if w else ""
    return not before or not before[0].isalnum() or tags[w - 1] in _OBJECT_TAGS


def _colour_said_as_nothing(
    words: Sequence[str], tags: Sequence[str], known_as: Sequence, w: int, best: Composition
) -> bool:
    """A word the lexicon takes for a colour (or a colour's one-edit typo) that the tagger
    reads as nothing, standing where a colour would, whose colour would change the task."""
    exact, typo = known_as[w]
    said = exact if exact is not None else typo
    if tags[w] != "O" or said not in lx.COLOR_TAGS or not words[w].isalpha():
        return False
    after = next((t for t in tags[w + 1 :] if t != "O"), "")  # "lemon coloured spheres"
    before = next((t for t in reversed(tags[:w]) if t != "O"), "")
    if after not in (*_OBJECT_TAGS, "REL") and before != "REL":
        return False
    return compose(words, [*tags[:w], said, *tags[w + 1 :]]) != best


def _near_a_colour(word: str, known_as: tuple[str | None, str | None], next_tag: str) -> bool:
    """A word the lexicon knows only as a typo of a filler, standing where a colour would
    and within two edits of a colour word ("bloo": "blood" or "blue")."""
    exact, typo = known_as
    if exact is not None or typo != "FILLER" or len(word) < 4 or not word.isalpha():
        return False
    if next_tag not in (*lx.SHAPE_TAGS, "THING", "ONES"):
        return False
    return any(lx.edit_distance(word, c) <= 2 for c in lx.colour_words())


def unlisted_words(ws: Sequence[str]) -> list[bool]:
    """Per word: the lexicon lists it neither exactly nor as a one-edit typo."""
    return [exact is None and typo is None for exact, typo in lx.hints(ws)]


class Reader:
    """Reads instructions into ``Reading``s (see the module doc); thread-safe, cached."""

    def __init__(self, encoder: TextEncoder, tagger: nn.Module, ambiguity: float = 0.2,
                 cache_size: int = 1024) -> None:  # fmt: skip
        if tagger.embed_dim != encoder.model_dim:
            raise ValueError(
                f"reader weights expect an encoder of width {tagger.embed_dim}; "
                f"{encoder.name_or_path} has {encoder.model_dim}"
            )
        self.encoder = encoder
        self.tagger = tagger.eval()
        self.ambiguity = float(ambiguity)
        self.cache_size = cache_size
        self._cache: OrderedDict[str, Reading] = OrderedDict()
        self._lock = threading.Lock()

    @classmethod
    def load(cls, path: str | Path | None = None, encoder: TextEncoder | None = None,
             **kwargs) -> Reader:  # fmt: skip
        """Weights from ``path`` (a folder with tagger.safetensors and config.json; None: the
        shipped reader); the encoder its config names unless one is given. Loading reads
        tensors and JSON only, never code."""
        from safetensors.torch import load_file

        folder = Path(path) if path else SHIPPED_DIR
        cfg_file, weights = folder / "config.json", folder / "tagger.safetensors"
        if not cfg_file.is_file() or not weights.is_file():
            raise FileNotFoundError(
                f"no reader in {folder}: it needs config.json and "
                "tagger.safetensors (make reader writes the shipped one)"
            )
        cfg = json.loads(cfg_file.read_text())
        t = cfg["tagger"]
        if t["tags"] != list(lx.TAGS) or t["hint_classes"] != list(lx.HINT_CLASSES):
            raise ValueError(
                f"reader {folder} was trained with other tags or lexicon classes; "
                "retrain it with make reader"
            )
        members = [WordTagger(t["embed_dim"], t["hidden"], t["heads"], t["layers"])
                   for _ in range(t.get("members", 1))]  # fmt: skip
        state = load_file(str(weights))
        if "members" not in t:  # a one-tagger folder (before ensembles)
            state = {f"members.0.{k}": v for k, v in state.items()}
        tagger = TaggerEnsemble(members)
        tagger.load_state_dict(state)
        if encoder is None:
            name = cfg["encoder"]["name_or_path"]
            encoder = TextEncoder(None if name == "default" else name,
                                  max_tokens=cfg["encoder"]["max_tokens"],
                                  layers=cfg["encoder"].get("layers"))  # fmt: skip
        kwargs.setdefault("ambiguity", cfg.get("ambiguity", 0.2))
        return cls(encoder, tagger, **kwargs)

    def probabilities(self, sentences: Sequence[Sequence[str]]) -> list[np.ndarray]:
        """Per sentence (W, len(TAGS)) tag probabilities."""
        states = word_states(self.encoder, sentences)
        hints = [torch.tensor(lx.hint_features(s)) for s in sentences]
        x, mask = pad(states)
        h, _ = pad(hints)
        with torch.inference_mode():
            p = self.tagger(x, h, mask).softmax(-1)
        return [p[i, : len(s)].numpy() for i, s in enumerate(sentences)]

    def read(self, text: object) -> Reading:
        """The reading of ``text``; bad text (not a string, empty, too long, not UTF-8) is a
        refusal too, never an exception."""
        try:
            clean = normalize_instruction(text)
        except InstructionTextError as e:
            shown = text if isinstance(text, str) else repr(text)
            return Reading(instruction=shown[:500], refusal=str(e), confidence=1.0)
        with self._lock:
            hit = self._cache.get(clean)
            if hit is not None:
                self._cache.move_to_end(clean)
                return hit
        reading = self._read(clean)
        with self._lock:
            self._cache[clean] = reading
            while len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        return reading

    def _read(self, clean: str) -> Reading:
        if "\ufffd" in clean:
            return Reading(clean, refusal="the instruction is not valid UTF-8 text (it holds "
                           "U+FFFD replacement characters)")  # fmt: skip
        ws = lx.words(clean)
        if not ws:
            return Reading(clean, refusal="this is not a request to collect objects; say "
                           "what to collect, e.g. 'collect the red boxes'")  # fmt: skip
        if len(ws) > MAX_WORDS:
            return Reading(clean, refusal=f"the instruction has {len(ws)} words; at most "
                           f"{MAX_WORDS} are read")  # fmt: skip
        try:
            probs = self.probabilities([ws])[0]
        except InstructionTextError as e:
            return Reading(clean, refusal=str(e))
        comp, confidence = decide(ws, probs, self.ambiguity, unlisted_words(ws))
        return Reading(clean, kinds=tuple(sorted(comp.kinds)), refusal=comp.refusal,
                       confidence=confidence)  # fmt: skip

    def tags(self, text: str) -> list[tuple[str, str]]:
        """(word, most likely tag) of each word of ``text``: what the composer was given."""
        ws = lx.words(normalize_instruction(text))
        probs = self.probabilities([ws])[0] if ws else np.zeros((0, len(lx.TAGS)))
        return [(w, lx.TAGS[int(i)]) for w, i in zip(ws, probs.argmax(1), strict=True)]

    def config_dict(self) -> dict:
        return {"encoder": {**self.encoder.config_dict(), "layers": self.encoder.layers},
                "tagger": self.tagger.config_dict(),
                "ambiguity": self.ambiguity}  # fmt: skip


def load_reader(path: str | Path | None = None, encoder: str | None = None,
                threads: int | None = 1) -> Reader:  # fmt: skip
    """``Reader.load`` with an optional encoder override (a Hugging Face name or path) and
    torch's intra-op threads set (1 suits a shared machine; None leaves them)."""
    from .text import EncoderNotFoundError

    if threads is not None:
        torch.set_num_threads(int(threads))
    try:
        enc = None
        if encoder:
            cfg = json.loads((Path(path or SHIPPED_DIR) / "config.json").read_text())
            enc = TextEncoder(None if encoder == "default" else encoder,
                              max_tokens=cfg["encoder"]["max_tokens"])  # fmt: skip
        return Reader.load(path, enc)
    except EncoderNotFoundError as e:
        raise RuntimeError(str(e)) from None
