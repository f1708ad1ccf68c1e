"""The Textual operator console. `model`, `gantt`, `plan_tree` and `plan_only` import no Textual;
the widgets and `app` do, so import them only when the console opens."""
