"""Per-point Taichi vector fields in their own SNode tree, regrown (doubling) as frames grow."""

import taichi as ti


class PointBuffers:
    def __init__(self, **components: int):
        """``PointBuffers(pos=3, colour=3)``: float32 vector fields of those sizes, by name."""
        self._components = components
        self.capacity = 0
        self._tree = None

    def ensure(self, n: int, limit: int | None = None) -> None:
        if n <= self.capacity:
            return
        self.destroy()
        if limit is not None and n >= limit:
            raise ValueError(f"{n} points: this renderer handles fewer than {limit}")
        self.capacity = max(n, 2 * self.capacity, 1024)
        if limit is not None:
            self.capacity = min(self.capacity, limit - 1)
        fb = ti.FieldsBuilder()
        fields = {name: ti.Vector.field(k, ti.f32) for name, k in self._components.items()}
        fb.dense(ti.i, self.capacity).place(*fields.values())
        self._tree = fb.finalize()
        for name, f in fields.items():
            setattr(self, name, f)

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None
