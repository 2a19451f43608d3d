"""The add-on's list of Blender classes, registered in order and unregistered in reverse.

Each module that defines Blender classes lists them in its ``CLASSES`` tuple; ``addon.__init__``
feeds those tuples to one :class:`ClassRegistry` in dependency order (property groups before
the operators and panels that use them, parent panels before their sub-panels).
"""
from __future__ import annotations

__all__ = ["ClassRegistry"]


class ClassRegistry:
    """Registers a fixed list of ``bpy.types`` subclasses and undoes exactly that.

    Unregistering walks the list backwards (children before parents, users before the
    property groups they point to) and only touches classes this registry registered, so a
    failed registration half-way through can be rolled back cleanly.
    """

    def __init__(self, classes=()):
        self._classes: list[type] = []
        self._registered: list[type] = []
        for cls in classes:
            self.add(cls)

    def add(self, cls: type) -> None:
        if cls in self._classes:
            raise ValueError(f"{cls.__name__} is listed twice")
        self._classes.append(cls)

    def extend(self, classes) -> None:
        for cls in classes:
            self.add(cls)

    @property
    def classes(self) -> tuple[type, ...]:
        return tuple(self._classes)

    @property
    def registered(self) -> tuple[type, ...]:
        return tuple(self._registered)

    def register(self) -> None:
        from bpy.utils import register_class

        try:
            for cls in self._classes:
                if cls in self._registered:
                    continue
                register_class(cls)
                self._registered.append(cls)
        except Exception:
            # Leave Blender as it was before the call, then let the error show.
            self.unregister()
            raise

    def unregister(self) -> None:
        from bpy.utils import unregister_class

        while self._registered:
            cls = self._registered.pop()
            try:
                unregister_class(cls)
            except RuntimeError:
                # Already gone (e.g. Blender unregistered it while reloading scripts).
                pass
