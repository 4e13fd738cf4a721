"""The dashboard's glue to Streamlit: shared resources, session state and small widgets.

Only app.py and pages/ import this package; the rlinf library never imports streamlit.
"""
