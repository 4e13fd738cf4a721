"""rlinf dashboard: `streamlit run app.py`. Navigation over the pages, nothing else."""

import streamlit as st

st.set_page_config(page_title="rlinf — RL as inference", page_icon="🧭", layout="wide")

pages = {
    "Train": [
        st.Page("pages/train.py", title="Train and watch", icon="🏃", default=True),
    ],
}
st.navigation(pages).run()
