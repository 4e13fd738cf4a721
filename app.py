"""rlinf dashboard: `streamlit run app.py`. Navigation over the pages, nothing else."""

import streamlit as st

st.set_page_config(page_title="rlinf — RL as inference", page_icon=":material/explore:", layout="wide")

pages = {
    "Train": [
        st.Page("app_pages/train.py", title="Train and watch", icon=":material/directions_run:", default=True),
    ],
    "The study": [
        st.Page("app_pages/theory.py", title="Why β = 1 wanders", icon=":material/functions:"),
        st.Page("app_pages/beta_sweep.py", title="β sweep", icon=":material/show_chart:"),
        st.Page("app_pages/inference.py", title="Exact vs variational", icon=":material/casino:"),
        st.Page("app_pages/multigoal.py", title="Multi-goal exploration", icon=":material/flag:"),
        st.Page("app_pages/finetune.py", title="Fine-tuning", icon=":material/tune:"),
    ],
    "Runs": [
        st.Page("app_pages/library.py", title="Run library", icon=":material/folder_open:"),
    ],
}
st.navigation(pages).run()
