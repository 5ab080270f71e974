// hydrodesign design report: page layout and styles. The report body is appended after this
// preamble by hydrodesign.report.document (the variables below are defined there first).
#set document(title: report-title, author: "hydrodesign")
#set page(
  paper: "a4",
  margin: (x: 2.3cm, top: 2.6cm, bottom: 2.4cm),
  header: context {
    if counter(page).get().first() > 1 [
      #set text(8.5pt, fill: luma(90))
      #report-short-title #h(1fr) hydrodesign design report
      #v(-0.6em)
      #line(length: 100%, stroke: 0.4pt + luma(150))
    ]
  },
  footer: context {
    if counter(page).get().first() > 1 [
      #set text(8.5pt, fill: luma(90))
      #h(1fr) #counter(page).display("1 / 1", both: true) #h(1fr)
    ]
  },
)
#set text(font: "New Computer Modern", size: 10.5pt, lang: "en")
#set par(justify: true, leading: 0.62em)
#show raw: set text(font: "DejaVu Sans Mono", size: 0.86em)
// captions with a short form for the lists of figures and tables: flex-caption(long, short)
#let in-outline = state("in-outline", false)
#show outline: it => { in-outline.update(true); it; in-outline.update(false) }
#let flex-caption(long, short) = context if in-outline.get() { short } else { long }
#set heading(numbering: "1.1")
// chapters follow each other on the page (no forced page break, which would leave the end of a
// short chapter half empty); image figures float to the top or bottom of a page, so that a
// figure too tall for the rest of a page does not leave a gap behind the text before it
#show heading.where(level: 1): it => {
  set text(15pt)
  block(above: 2.2em, below: 1.0em, it)
}
#show figure.where(kind: image): set figure(placement: auto)
#show heading.where(level: 2): set block(above: 1.4em, below: 0.8em)
#set math.equation(numbering: "(1)", supplement: [Eq.])
#show figure.where(kind: table): set figure.caption(position: top)
#show figure.where(kind: table): set block(breakable: true)
#show figure.caption: set text(9.5pt)
#show figure: set block(above: 1.2em, below: 1.4em)
#set table(
  stroke: (x, y) => if y == 0 { (top: 0.8pt, bottom: 0.5pt) } else { none },
  inset: (x: 0.45em, y: 0.38em),
)
#show table: set text(9pt)
#show table: set par(justify: false)
#show ref: it => {
  // equations are referred to as "Eq. (1)"
  let el = it.element
  if el != none and el.func() == math.equation {
    link(el.location(), [Eq.~#numbering("(1)", ..counter(math.equation).at(el.location()))])
  } else { it }
}
