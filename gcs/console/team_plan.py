"""The hierarchical team plan as a tree; the current marking is marked ▶; a node shows its projection."""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, ScrollableContainer
from textual.reactive import reactive
from textual.widgets import Static, Tree
from textual.widgets.tree import TreeNode as TextualNode

from gcs.views.plan_tree import TreeNode, projection_text, span


def node_label(n: TreeNode) -> Text:
    """A tree line, readable without colour: ▶ marks where vehicles are now."""
    t = Text("▶ " if n.active else "  ", style="bold yellow" if n.active else "")
    t.append(n.label, style="bold" if n.active else "")
    t.append(f"  {span(n.start, n.end)}", style="dim")
    return t


class TeamPlanView(Horizontal):
    """`root` is the tree to show; `team_plan` (a TeamPlan or None) gives the projections."""

    DEFAULT_CSS = """
    TeamPlanView { height: 1fr; }
    TeamPlanView > Tree { width: 1fr; min-width: 30; }
    TeamPlanView > ScrollableContainer { width: 1fr; }
    TeamPlanView #projection { width: auto; }
    """

    root: reactive[TreeNode | None] = reactive(None)

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.team_plan: Any = None

    def compose(self) -> ComposeResult:
        tree: Tree[TreeNode] = Tree("no plan yet", id="team-tree")
        tree.show_root = True
        tree.guide_depth = 2
        yield tree
        with ScrollableContainer(id="projection-scroll"):
            yield Static("select a node to see its projection", id="projection")

    def watch_root(self, root: TreeNode | None) -> None:
        if not self.is_mounted:
            return
        tree = self.query_one(Tree)
        keep = tree.cursor_node.data.id if tree.cursor_node is not None and tree.cursor_node.data else None
        tree.clear()
        if root is None:
            tree.root.set_label("no plan yet: press p to plan")
            tree.root.data = None
            return
        tree.root.set_label(node_label(root))
        tree.root.data = root
        found: list[TextualNode[TreeNode]] = []

        def add(parent: TextualNode, n: TreeNode) -> None:
            for c in n.children:
                node = parent.add(node_label(c), data=c, expand=True, allow_expand=bool(c.children))
                if c.id == keep:
                    found.append(node)
                add(node, c)

        add(tree.root, root)
        tree.root.expand()
        if found:
            tree.move_cursor(found[0])
        self._show((found[0].data if found else None) or root)  # every node added carries its TreeNode

    def on_mount(self) -> None:
        self.watch_root(self.root)

    def on_tree_node_highlighted(self, event: Tree.NodeHighlighted) -> None:
        event.stop()
        if isinstance(event.node.data, TreeNode):
            self._show(event.node.data)

    def _show(self, n: TreeNode) -> None:
        self.query_one("#projection", Static).update(Text(projection_text(self.team_plan, n), no_wrap=True))
