"""The SynHOTS / HOTS domain: object catalogues, concept vocabulary and spatial concepts."""

from nsman.domain.catalogue import COLORS, MATERIALS, SUPERCATEGORIES, Catalogue, Instance, hots, synhots
from nsman.domain.spatial import HYPER_RELATIONS, LOCATIONS, RELATIONS
from nsman.domain.vocabulary import KINDS, TAG_OF_KIND, Vocabulary, vocabulary

__all__ = [
    "COLORS", "HYPER_RELATIONS", "KINDS", "LOCATIONS", "MATERIALS", "RELATIONS", "SUPERCATEGORIES",
    "TAG_OF_KIND", "Catalogue", "Instance", "Vocabulary", "hots", "synhots", "vocabulary",
]
