"""The Train page's sections, one module each; app.py composes them (layout only: training is
rlinf.live's, configs rlinf.core.config's, figures rlinf.viz's)."""
