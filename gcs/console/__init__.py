"""The Textual operator console. `model` and `plan_only` import no Textual (nor do `gcs.views`);
the widgets and `app` do, so import them only when the console opens."""
