"""The operator console: a thin Textual app that shows ConsoleState snapshots and calls a ConsoleBackend.

One event loop: the backend's jobs (links, telemetry, the run) are this app's workers; the backend hands
each new state to `_publish`, shown once per turn of the loop (a newer state replaces one not yet shown)."""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Coroutine, Iterable
from typing import Any, ClassVar

from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.reactive import reactive
from textual.screen import Screen
from textual.widgets import Footer, TabbedContent, TabPane

from gcs.console.event_log import EventLog
from gcs.console.fleet_table import FleetTable
from gcs.console.guide_keys import GuideKeys
from gcs.console.help_screen import HelpScreen
from gcs.console.items_view import ItemsView
from gcs.console.map_view import MapView
from gcs.console.messages_view import MessagesView
from gcs.console.mission_keys import MissionKeys
from gcs.console.model import ConsoleBackend, ConsoleState, EventRow, Severity
from gcs.console.ports import Handlers, Ports
from gcs.console.proposal_card import ProposalCard
from gcs.console.recent_events import RecentEvents
from gcs.console.repair_keys import RepairKeys
from gcs.console.safety_keys import SafetyKeys
from gcs.console.status_bar import StatusBar
from gcs.console.team_plan import TeamPlanView
from gcs.console.timeline import Timeline
from gcs.console.upload_panel import UploadPanel
from gcs.views.plan_tree import TreeNode, from_schedule, from_team_plan
from missions.errors import ElaiaError

ROOMY_HEIGHT = 34  # rows from which the recent events stay on screen under the tabs
TABS = (
    ("tab-timeline", "Timeline"),
    ("tab-map", "Map"),
    ("tab-team", "Team plan"),
    ("tab-items", "Items"),
    ("tab-events", "Events"),
    ("tab-messages", "Messages"),
)

# (key, action, footer word or "" to keep it out of the footer, description); the help screen and
# the command palette use the same table
ACTIONS: tuple[tuple[str, str, str, str], ...] = (
    ("p", "plan", "Plan", "Plan the mission"),
    ("u", "upload", "Upload", "Upload every vehicle's items"),
    ("s", "start", "Start", "Start the mission (asks first)"),
    ("z", "pause", "", "Pause the mission"),
    ("r", "resume", "", "Resume the mission"),
    ("h", "hold", "", "Hold the selected vehicle (the mission's reaction mode)"),
    ("H", "hold_all", "", "Hold every vehicle (asks first)"),
    ("t", "rtl", "", "RTL the selected vehicle"),
    ("T", "rtl_all", "", "RTL every vehicle (asks first)"),
    ("l", "land", "", "Land the selected vehicle (a rover holds, then disarms)"),
    ("L", "land_all", "", "Land every vehicle (rovers hold, then disarm; asks first)"),
    ("d", "disarm", "", "Disarm the selected vehicle (refused while a copter flies)"),
    ("D", "disarm_all", "", "Disarm every vehicle (not the copters flying; asks first)"),
    ("K", "force_disarm", "", "Force-disarm the selected vehicle, even flying (asks first: D to confirm)"),
    ("g", "goto", "", "Guide the selected vehicle to a point or an altitude (the plan holds it)"),
    ("c", "claims", "", "Answer a sysid claimed by two addresses: which is the vehicle"),
    ("n", "replan", "", "Replan the remaining mission"),
    ("a", "approve", "", "Approve the oldest pending repair"),
    ("x", "reject", "", "Reject the oldest pending repair"),
    ("m", "toggle_auto", "", "Toggle automatic repair"),
    ("f", "fault", "", "Inject a fault (simulated fleet)"),
    ("question_mark", "help", "Help", "Help: the keys"),
    ("q", "quit", "Quit", "Quit"),
)


OWN = ("help", "quit")  # actions of the app itself; every other one is a key handler's (`action_do`)


def _key_label(key: str) -> str:
    return {"question_mark": "?"}.get(key, key)


class ConsoleApp(App[None]):
    """Routes: backend → `state` → widgets (attributes down); keys and widget messages → the key handlers
    (mission, safety, repair), each given the app's narrow ports, which call the backend (up)."""

    CSS_PATH = "app.tcss"
    TITLE = "Elaia GCS"
    BINDINGS: ClassVar = [
        *(
            Binding(k, a if a in OWN else f"do('{a}')", short or desc, show=bool(short))
            for k, a, short, desc in ACTIONS
        ),
        *(Binding(str(i + 1), f"tab('{tid}')", name, show=False) for i, (tid, name) in enumerate(TABS)),
    ]

    state: reactive[ConsoleState | None] = reactive(None, always_update=True)
    selected: reactive[str | None] = reactive(None)

    def __init__(self, backend: ConsoleBackend, *, plan_on_start: bool = False) -> None:
        super().__init__()
        self.backend = backend
        self.plan_on_start = plan_on_start
        self._notes: list[tuple[int, EventRow]] = []  # the app's own lines, after that many backend events
        self._tree_key: tuple[Any, ...] | None = None
        self._tree: TreeNode | None = None
        self._pending: ConsoleState | None = None  # published, not shown yet
        self._recent = RecentEvents(id="recent")
        ports = Ports(
            backend=backend,
            act=self._act,
            note=self.note,
            ask=self.push_screen,
            state=lambda: self.state,
            selected=lambda: self.selected,
            work=lambda coro, name: self.run_worker(coro, name=name, group=name),
            exit=self.exit,
        )
        self.safety = SafetyKeys(ports)
        self.repairs = RepairKeys(ports)
        self.mission_keys = MissionKeys(
            ports,
            upload_reset=lambda: self.query_one(UploadPanel).reset(),
            upload_progress=lambda v, done, total: self.query_one(UploadPanel).progress(v, done, total),
        )
        self.guide = GuideKeys(ports)
        self.handlers: Handlers = {
            **self.mission_keys.handlers(),
            **self.safety.handlers(),
            **self.repairs.handlers(),
            **self.guide.handlers(),
        }

    # --- layout -----------------------------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield FleetTable(id="fleet")
        with TabbedContent(initial="tab-timeline", id="tabs"):
            with TabPane("Timeline", id="tab-timeline"):
                yield Timeline(id="timeline")
            with TabPane("Map", id="tab-map"):
                yield MapView(id="map")
            with TabPane("Team plan", id="tab-team"):
                yield TeamPlanView(id="team")
            with TabPane("Items", id="tab-items"):
                yield ItemsView(id="items")
            with TabPane("Events", id="tab-events"):
                yield EventLog(id="log")
            with TabPane("Messages", id="tab-messages"):
                yield MessagesView(id="messages")
        self._recent = RecentEvents(id="recent")
        yield self._recent
        yield UploadPanel(id="upload")
        yield StatusBar(id="status")
        yield Footer()

    def on_mount(self) -> None:
        first = self.backend.connect(self._publish, self._start_job)
        self.query_one(ItemsView).origin = first.mission.origin
        self.sub_title = first.mission.name
        self.state = first
        if self.plan_on_start:
            self.handlers["plan"]()

    async def on_unmount(self) -> None:
        # however the app ends (quit, an error, a test leaving run_test), the backend lets go of the links
        await self.backend.close()

    def on_resize(self) -> None:
        # a tall terminal keeps the latest events in view whatever tab is shown
        self._recent.display = self.size.height >= ROOMY_HEIGHT

    def _start_job(self, coro: Coroutine[Any, Any, Any], name: str) -> Any:
        """The backend's jobs (links, telemetry, the run) as workers of this app, on its loop."""
        return self.run_worker(coro, name=name, group="backend", exit_on_error=False)

    def _publish(self, state: ConsoleState) -> None:
        """The backend's sink: the state is shown on the next turn of the loop, the latest one only."""
        if self._pending is None:
            self.call_next(self._show_published)
        self._pending = state

    def _show_published(self) -> None:
        state, self._pending = self._pending, None
        if state is not None and self.is_running:  # not once the app is closing (its widgets are going)
            self.state = state

    # --- state down -------------------------------------------------------------------------------
    def watch_state(self, old: ConsoleState | None, state: ConsoleState | None) -> None:
        if state is None:
            return
        if self.selected is None or state.vehicle(self.selected) is None:
            self.selected = state.vehicles[0].name if state.vehicles else None
        self.query_one(FleetTable).rows_data = state.vehicles
        self._show_tab(state)
        log = self.query_one(EventLog)
        log.events = self.query_one(RecentEvents).events = self.events()
        log.proposals = state.proposals
        self.query_one(StatusBar).state = state
        panel = self.query_one(UploadPanel)
        for vehicle, up in state.uploads.items():  # uploads the backend starts itself (e.g. after a repair)
            panel.progress(vehicle, up.done, up.total, up.failed)
        before = {p.id for p in old.pending()} if old is not None else set()
        for p in state.pending():
            if p.id not in before:
                self.notify(
                    f"repair {p.id}: {p.summary} — a approve, x reject (Events tab)",
                    title="repair proposed",
                    timeout=10,
                )

    def _show_tab(self, state: ConsoleState) -> None:
        """The state to the view of the tab shown only (the others get it when shown): a hidden view's
        change still lays the whole screen out, on the loop the run shares. The event log always gets it."""
        tab = self.query_one(TabbedContent).active
        if tab == "tab-timeline":
            self.query_one(Timeline).state = state
        elif tab == "tab-map":
            self.query_one(MapView).state = state
        elif tab == "tab-team":
            team = self.query_one(TeamPlanView)
            team.team_plan = state.hierarchy
            team.root = self._team_tree(state)
        elif tab == "tab-items":
            self._show_items()
        elif tab == "tab-messages":
            self.query_one(MessagesView).messages = state.messages

    def on_tabbed_content_tab_activated(self, _event: TabbedContent.TabActivated) -> None:
        if self.state is not None:
            self._show_tab(self.state)

    def _team_tree(self, state: ConsoleState) -> TreeNode | None:
        key = (id(state.hierarchy), id(state.schedule), state.marking)
        if key != self._tree_key:
            self._tree_key = key
            if state.hierarchy is not None:
                self._tree = from_team_plan(state.hierarchy, state.marking)
            elif state.schedule is not None:
                self._tree = from_schedule(state.mission, state.schedule)
            else:
                self._tree = None
        return self._tree

    def watch_selected(self, name: str | None) -> None:
        self.query_one(MapView).selected = name
        self._show_items()

    def _show_items(self) -> None:
        state, name = self.state, self.selected
        if state is None:
            return
        row = state.vehicle(name) if name else None
        current = state.current_item.get(name) if name else None
        if current is None and row is not None:
            current = row.current_item
        items_from = row.items_from if row is not None else 0
        self.query_one(ItemsView).show(name, state.items.get(name, ()) if name else (), current, items_from=items_from)

    def events(self) -> tuple[EventRow, ...]:
        """The backend's events with the app's own notes merged in where they happened."""
        events = list(self.state.events) if self.state is not None else []
        for at, row in reversed(self._notes):
            events.insert(min(at, len(events)), row)
        return tuple(events)

    def note(self, kind: str, text: str, severity: Severity = "info") -> None:
        """A line of the app's own in the event log (failed actions, refusals)."""
        state = self.state
        self._notes.append(
            (
                len(state.events) if state else 0,
                EventRow(time=state.now if state else None, kind=kind, text=text, severity=severity),
            )
        )
        self.query_one(EventLog).events = self.query_one(RecentEvents).events = self.events()

    def on_fleet_table_vehicle_selected(self, message: FleetTable.VehicleSelected) -> None:
        self.selected = message.name

    def on_proposal_card_decided(self, message: ProposalCard.Decided) -> None:
        self.repairs.decided(message.proposal, message.approve)

    # --- keys -------------------------------------------------------------------------------------

    def action_do(self, action: str) -> None:
        """A key of ACTIONS: its handler (mission, safety or repair keys)."""
        self.handlers[action]()

    async def action_quit(self) -> None:
        await self.safety.quit()

    def _act(self, label: str, call: Callable[..., Awaitable[None]], *args: Any) -> None:
        """Run a backend action in a worker, once at a time per action; failures go to the log."""
        if any(w.name == label and not w.is_finished for w in self.workers):
            self.notify(f"{label} is already running", severity="warning")
            return
        self.run_worker(self._run(label, call, *args), name=label, group="actions")

    async def _run(self, label: str, call: Callable[..., Awaitable[None]], *args: Any) -> None:
        try:
            await call(*args)
        except ElaiaError as e:
            self.note(label, f"{e.title}: {e}", "error")
            self.notify(str(e), title=f"{label}: {e.title}", severity="error")

    def action_help(self) -> None:
        keys = [(_key_label(k), d) for k, _a, _s, d in ACTIONS]
        keys += [(str(i + 1), f"Show the {name} tab") for i, (_tid, name) in enumerate(TABS)]
        self.push_screen(HelpScreen(keys))

    def action_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab

    # --- command palette --------------------------------------------------------------------------

    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        yield from super().get_system_commands(screen)
        for key, action, _short, desc in ACTIONS:
            if action in OWN:
                continue
            yield SystemCommand(desc, f"key {_key_label(key)}", self.handlers[action])
        injected = self.state.faults_injected if self.state is not None else ()
        for name in (f for f in self.backend.faults() if f not in injected):
            yield SystemCommand(
                f"Inject fault: {name}",
                "simulated fleet",
                lambda n=name: self._act(f"fault {n}", self.backend.inject_fault, n),
            )
        for tid, name in TABS:
            yield SystemCommand(f"Show {name}", "tab", lambda t=tid: self.action_tab(t))
