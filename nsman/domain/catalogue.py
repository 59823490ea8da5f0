"""Object catalogues of SynHOTS (58 instances) and HOTS (46 instances), loaded from package data.

The catalogue is data (``data/synhots_catalogue.tsv``, ``data/hots_catalogue.tsv``); this module only
parses and validates it. Every error names the file, the line and the field. :func:`hots_sim` is the HOTS
catalogue with a procedural shape and a size per instance (``data/hots_sim_shapes.tsv``), what the renderer
needs for the HOTS-like stand-in domain (``configs/data/hots_sim.yaml``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

DATA = resources.files("nsman.domain") / "data"

SUPERCATEGORIES: tuple[str, ...] = ("edible", "electronics", "fruits", "kitchenware", "stationery")
COLORS: tuple[str, ...] = (
    "red", "yellow", "purple", "pink", "black", "silver", "orange", "green", "blue", "white",
)
MATERIALS: tuple[str, ...] = (
    "glass", "metal", "paper", "ceramic", "aluminium", "organic", "plastic", "synthetic",
)


class CatalogueError(ValueError):
    """A catalogue file is malformed; the message names the file, line and field."""


@dataclass(frozen=True)
class Instance:
    """One object model of the catalogue."""

    name: str
    supercategory: str
    category: str
    color: str
    material: str
    shape: str = "box"
    dims: tuple[float, float, float] = (0.1, 0.1, 0.1)  # metres (lx, ly, lz), upright
    open_names: tuple[str, ...] = ()  # instance-level names used in training
    heldout_open: tuple[str, ...] = ()  # instance-level names kept for the gen-test split

    @property
    def volume(self) -> float:
        return self.dims[0] * self.dims[1] * self.dims[2]

    @property
    def has_open_concept(self) -> bool:
        return bool(self.open_names or self.heldout_open)


@dataclass(frozen=True)
class Catalogue:
    name: str
    instances: tuple[Instance, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_name", {i.name: i for i in self.instances})

    def __len__(self) -> int:
        return len(self.instances)

    def __iter__(self):
        return iter(self.instances)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name  # type: ignore[attr-defined]

    def __getitem__(self, name: str) -> Instance:
        try:
            return self._by_name[name]  # type: ignore[attr-defined]
        except KeyError:
            raise KeyError(f"unknown instance {name!r} in catalogue {self.name!r}") from None

    @property
    def categories(self) -> tuple[str, ...]:
        return tuple(sorted({i.category for i in self.instances}))

    @property
    def colors(self) -> tuple[str, ...]:
        return tuple(sorted({i.color for i in self.instances}))

    @property
    def materials(self) -> tuple[str, ...]:
        return tuple(sorted({i.material for i in self.instances}))

    @property
    def supercategories(self) -> tuple[str, ...]:
        return tuple(sorted({i.supercategory for i in self.instances}))

    def count(self, attribute: str, value: str) -> int:
        """Number of instances whose ``attribute`` (category, color, ...) equals ``value``."""
        return sum(getattr(i, attribute) == value for i in self.instances)


def _split_names(cell: str) -> tuple[str, ...]:
    return tuple(n.strip().lower() for n in cell.split("|") if n.strip())


def _read_rows(path, label: str) -> list[tuple[int, dict[str, str]]]:
    text = path.read_text(encoding="utf-8")
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line and not line.startswith("#")]
    if not lines:
        raise CatalogueError(f"{label}: no header line")
    header = lines[0][1].split("\t")
    rows = []
    for n, line in lines[1:]:
        cells = line.split("\t")
        if len(cells) > len(header):
            raise CatalogueError(f"{label}:{n}: {len(cells)} fields, header has {len(header)}")
        cells += [""] * (len(header) - len(cells))
        rows.append((n, dict(zip(header, cells))))
    return rows



def _dims(row: dict, label: str, n: int) -> tuple[float, float, float]:
    """A row's lx / ly / lz in metres (the file holds centimetres); CatalogueError naming the line otherwise."""
    try:
        dims = tuple(float(row[k]) / 100.0 for k in ("lx", "ly", "lz"))  # cm -> m
    except ValueError:
        raise CatalogueError(f"{label}:{n}: fields lx/ly/lz must be numbers (cm)") from None
    if min(dims) <= 0:
        raise CatalogueError(f"{label}:{n}: fields lx/ly/lz must be positive")
    return dims  # type: ignore[return-value]

def parse_catalogue(path, name: str, *, require_dims: bool = True, closed_attributes: bool = True) -> Catalogue:
    """Parse a catalogue TSV.

    ``require_dims`` is False for HOTS, whose file has no shapes or sizes; ``closed_attributes`` is False
    for HOTS too, whose real objects bring a few attribute values SynHOTS lacks (e.g. colour transparent).
    """
    label = str(path) if isinstance(path, (str, Path)) else path.name
    required = ["instance", "supercategory", "category", "color", "material"]
    if require_dims:
        required += ["shape", "lx", "ly", "lz"]
    instances: list[Instance] = []
    seen: set[str] = set()
    for n, row in _read_rows(path, label):
        for f in required:
            if not row.get(f, "").strip():
                raise CatalogueError(f"{label}:{n}: field {f!r} is missing or empty")
        if row["instance"] in seen:
            raise CatalogueError(f"{label}:{n}: field 'instance': duplicate name {row['instance']!r}")
        seen.add(row["instance"])
        for f, allowed in (("supercategory", SUPERCATEGORIES), ("color", COLORS), ("material", MATERIALS)):
            if (closed_attributes or f == "supercategory") and row[f] not in allowed:
                raise CatalogueError(f"{label}:{n}: field {f!r}: {row[f]!r} is not one of {', '.join(allowed)}")
        dims = (0.1, 0.1, 0.1)
        if require_dims:
            dims = _dims(row, label, n)
        instances.append(
            Instance(
                name=row["instance"],
                supercategory=row["supercategory"],
                category=row["category"],
                color=row["color"],
                material=row["material"],
                shape=row.get("shape") or "box",
                dims=dims,  # type: ignore[arg-type]
                open_names=_split_names(row.get("open_names", "")),
                heldout_open=_split_names(row.get("heldout_open", "")),
            )
        )
    return Catalogue(name=name, instances=tuple(instances))


@cache
def synhots() -> Catalogue:
    """The 58-instance SynHOTS catalogue."""
    return parse_catalogue(DATA / "synhots_catalogue.tsv", "synhots")


@cache
def hots() -> Catalogue:
    """The 46-instance real HOTS catalogue (no meshes or sizes: objects are observed, not rendered)."""
    return parse_catalogue(DATA / "hots_catalogue.tsv", "hots", require_dims=False, closed_attributes=False)


def with_shapes(base: Catalogue, path, name: str) -> Catalogue:
    """``base`` with each instance's ``shape`` and ``dims`` read from a TSV (instance, shape, lx, ly, lz in cm);
    every instance of ``base`` needs exactly one row and no row may name another instance."""
    from dataclasses import replace

    label = str(path) if isinstance(path, (str, Path)) else path.name
    rows: dict[str, tuple[str, tuple[float, float, float]]] = {}
    for n, row in _read_rows(path, label):
        for f in ("instance", "shape", "lx", "ly", "lz"):
            if not row.get(f, "").strip():
                raise CatalogueError(f"{label}:{n}: field {f!r} is missing or empty")
        inst = row["instance"]
        if inst not in base:
            raise CatalogueError(f"{label}:{n}: field 'instance': {inst!r} is not an instance of catalogue {base.name!r}")
        if inst in rows:
            raise CatalogueError(f"{label}:{n}: field 'instance': duplicate name {inst!r}")
        rows[inst] = (row["shape"].strip(), _dims(row, label, n))  # type: ignore[assignment]
    missing = [i.name for i in base if i.name not in rows]
    if missing:
        raise CatalogueError(f"{label}: no row for {', '.join(missing)} (every {base.name} instance needs a shape)")
    return Catalogue(name=name, instances=tuple(replace(i, shape=rows[i.name][0], dims=rows[i.name][1]) for i in base))


@cache
def hots_sim() -> Catalogue:
    """The 46 HOTS instances (names and attributes of :func:`hots`, in its order) with procedural shapes and
    sizes, for rendering the HOTS-like stand-in domain."""
    return with_shapes(hots(), DATA / "hots_sim_shapes.tsv", "hots_sim")


CATALOGUES = {"synhots": synhots, "hots": hots_sim}  # data.catalogue of a generator preset -> the catalogue rendered


__all__ = [
    "CATALOGUES", "COLORS", "MATERIALS", "SUPERCATEGORIES", "Catalogue", "CatalogueError", "Instance",
    "hots", "hots_sim", "parse_catalogue", "synhots", "with_shapes",
]
