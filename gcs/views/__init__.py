"""Views of a plan that any front end draws (Gantt rows, the team-plan tree): pure, no Textual."""
