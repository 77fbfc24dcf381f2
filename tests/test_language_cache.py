"""EmbeddingCache: the encoder runs once per distinct instruction."""

import pytest
import torch

from findshape_language.cache import EmbeddingCache
from findshape_language.encoder import TextEncoder

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def enc() -> TextEncoder:
    return TextEncoder.tiny_random(seed=1)


def test_hits_skip_the_encoder(enc):
    cache = EmbeddingCache(enc)
    calls, texts = enc.calls, enc.texts_encoded
    cache.get_batch(["red box", "blue ball", "red box"])
    assert enc.calls == calls + 1 and enc.texts_encoded == texts + 2
    assert (cache.hits, cache.misses) == (1, 2)
    cache.get("  red   box ")  # same key after whitespace normalisation
    cache.get_batch(["blue ball", "red box"])
    assert enc.calls == calls + 1 and (cache.hits, cache.misses) == (4, 2)
    assert "red\tbox" in cache and len(cache) == 2 and "" not in cache


def test_entries_are_trimmed_detached_cpu_and_match_the_encoder(enc):
    cache = EmbeddingCache(enc)
    texts = ["go", "find every yellow ball and then the red box"]
    hidden, mask = cache.get_batch(texts)
    ref_hidden, ref_mask = enc.encode(texts)
    assert torch.equal(mask, ref_mask)
    torch.testing.assert_close(hidden[mask], ref_hidden[ref_mask])
    assert (hidden[~mask] == 0).all()
    one, one_mask = cache.get("go")
    assert one.shape == (int(ref_mask[0].sum()), enc.dim) and one_mask.all()
    assert one.device.type == "cpu" and not one.requires_grad and one.grad_fn is None


def test_lru_eviction(enc):
    cache = EmbeddingCache(enc, maxsize=2)
    cache.get("a box")
    cache.get("a ball")
    cache.get("a box")  # refresh
    cache.get("a green ball")  # evicts "a ball"
    assert "a box" in cache and "a green ball" in cache and "a ball" not in cache
    with pytest.raises(ValueError):
        EmbeddingCache(enc, maxsize=0)
