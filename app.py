"""rlinf dashboard: `streamlit run app.py`. Navigation over the pages, nothing else."""

import streamlit as st

st.set_page_config(page_title="rlinf — RL as inference", page_icon="🧭", layout="wide")

pages = {
    "Train": [
        st.Page("pages/train.py", title="Train and watch", icon="🏃", default=True),
    ],
    "The study": [
        st.Page("pages/theory.py", title="Why β = 1 wanders", icon="📐"),
        st.Page("pages/beta_sweep.py", title="β sweep", icon="📈"),
        st.Page("pages/inference.py", title="Exact vs variational", icon="🎲"),
        st.Page("pages/multigoal.py", title="Multi-goal exploration", icon="🎯"),
        st.Page("pages/finetune.py", title="Fine-tuning", icon="🔧"),
    ],
    "Runs": [
        st.Page("pages/library.py", title="Run library", icon="🗂️"),
    ],
}
st.navigation(pages).run()
