"""What the browser tests and the benches share: a real `streamlit run app.py` on a free loopback
port, and Debian's chromium with the page's JS probes. Importable from the checkout root
(pytest's pythonpath, `python -m bench.NAME`)."""
