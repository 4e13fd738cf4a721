"""What a grid picture looks like on screen, read from the SVG plotly drew: the cell size, the
boxes of every text and arrow, and whether a picture wider than its box can scroll to its end.

``GEOMETRY`` is a page function taking a document; :func:`problems` turns its answer into the
list of what is unreadable (empty when the picture is readable)."""

from __future__ import annotations

GEOMETRY = """(doc) => {
  const box = (el) => { const r = el.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
  return [...doc.querySelectorAll('.js-plotly-plot')].filter(el => el._fullLayout && el._fullLayout.yaxis
      && el._fullLayout.yaxis.range && el._fullLayout.yaxis.range[0] > el._fullLayout.yaxis.range[1]).map(el => {
    const L = el._fullLayout;
    const r = el.querySelector('.main-svg').getBoundingClientRect();
    // the ancestors that hide what overflows them, inside out: the first narrower than the
    // picture must scroll to its whole width (then the ancestors beyond it see that box, not the
    // picture); any other that is narrower than what it holds cuts the picture
    let clipped = false, scrolls = true, seen = [r.left, r.right], width = r.width;
    for (let a = el.parentElement; a; a = a.parentElement) {
      const st = getComputedStyle(a), ar = a.getBoundingClientRect();
      const hides = st.overflowX !== 'visible' || a === doc.documentElement;
      if (hides && (seen[1] > ar.right + 1 || seen[0] < ar.left - 1)) {
        clipped = true;
        const scrollable = (st.overflowX === 'auto' || st.overflowX === 'scroll') && a !== doc.documentElement;
        scrolls = scrolls && scrollable && a.scrollWidth >= width - 1;
        seen = [ar.left, ar.right];
        width = ar.width;
      }
    }
    const texts = [...el.querySelectorAll('.textpoint text, .gtitle, .cbtitle text')]
        .filter(t => t.textContent.trim() && getComputedStyle(t).display !== 'none').map(t => [t.textContent, box(t)]);
    const arrows = [...el.querySelectorAll('.scatterlayer .trace')].flatMap(tr => {
      const d = tr.__data__ && tr.__data__[0] && tr.__data__[0].trace;
      if (!d || d.name !== 'π(a|s)') return [];
      return [...tr.querySelectorAll('.point'), ...tr.querySelectorAll('.js-line')].map(box);
    });
    return {cell: L.xaxis._length / (L.xaxis.range[1] - L.xaxis.range[0]),
            cellY: L.yaxis._length / Math.abs(L.yaxis.range[1] - L.yaxis.range[0]),
            title: L.title && L.title.text, width: r.width, clipped, scrolls, texts, arrows};
  });
}"""


def _overlap(a, b, slack: float = 0.5) -> bool:
    return a[0] < b[2] - slack and b[0] < a[2] - slack and a[1] < b[3] - slack and b[1] < a[3] - slack


def problems(pictures: list[dict], min_cell: float = 40.0) -> list[str]:
    """Everything unreadable about ``pictures`` (GEOMETRY's answer)."""
    out = []
    for p in pictures:
        name = p["title"]
        if p["cell"] < min_cell or abs(p["cell"] - p["cellY"]) > 1:
            out.append(f"{name}: cells {p['cell']:.0f}×{p['cellY']:.0f} px")
        if p["clipped"] and not p["scrolls"]:
            out.append(f"{name}: cut at its box's edge and no scroll")
        texts = p["texts"]
        for i, (t, a) in enumerate(texts):
            for u, b in texts[i + 1 :]:
                if _overlap(a, b):
                    out.append(f"{name}: {t!r} over {u!r}")
            if any(_overlap(a, arrow, 1.0) for arrow in p["arrows"]):
                out.append(f"{name}: {t!r} under an arrow")
    return out
