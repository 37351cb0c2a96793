"""The lineage record: one entry for everyone who ever lived (id, parents, birth and death
tick, cause of death, body size, genome hash, children, energy gathered), kept as JSON."""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["LineageEntry", "Lineage", "CAUSES"]

CAUSES = ("energy", "age", "culled")


@dataclass
class LineageEntry:
    id: int
    parents: list[int]
    birth_tick: int
    num_modules: int
    genome_hash: str
    death_tick: int | None = None
    cause: str | None = None
    children: int = 0
    gathered: float = 0.0


class Lineage:
    """Entries by id, in birth order."""

    def __init__(self) -> None:
        self.entries: dict[int, LineageEntry] = {}

    def born(self, entry: LineageEntry) -> None:
        if entry.id in self.entries:
            raise ValueError(f"individual {entry.id} is already in the lineage")
        self.entries[entry.id] = entry
        for p in entry.parents:
            if p in self.entries:
                self.entries[p].children += 1

    def died(self, ind_id: int, tick: int, cause: str, gathered: float) -> None:
        if cause not in CAUSES:
            raise ValueError(f"cause of death must be one of {CAUSES}, got {cause!r}")
        e = self.entries[ind_id]
        e.death_tick, e.cause, e.gathered = tick, cause, gathered

    def __len__(self) -> int:
        return len(self.entries)

    def ancestors(self, ind_id: int) -> set[int]:
        """Every ancestor of ``ind_id`` that is in the record."""
        out: set[int] = set()
        todo = list(self.entries[ind_id].parents)
        while todo:
            p = todo.pop()
            if p in out or p not in self.entries:
                continue
            out.add(p)
            todo.extend(self.entries[p].parents)
        return out

    def to_state(self) -> list[dict]:
        return [asdict(e) for e in self.entries.values()]

    @classmethod
    def from_state(cls, rows: list[dict]) -> "Lineage":
        lin = cls()
        for r in rows:
            lin.entries[int(r["id"])] = LineageEntry(**r)
        return lin
