"""Interleaved ours-vs-NLTK loop of parse_speed.py, repeated; prints CPU rates and ratio per repeat."""
import sys, time, statistics
import numpy as np
import parse_speed as ps
from progport.ccg import Parser, load_lexicon
from progport.ccg.templates import sample_sentences
from nltk.ccg import chart as nltk_chart, lexicon as nltk_lexicon
lex = load_lexicon()
parser = Parser(lex)
rng = np.random.default_rng(0)
warm = sample_sentences(np.random.default_rng(1), 200, "train")
train = ps.distinct(sample_sentences(rng, 3000, "train"))
warm = [s for s in warm if s.text not in {t.text for t in train}]
nl = nltk_lexicon.fromstring(ps.nltk_lexicon_text(lex), include_semantics=True)
np_ = nltk_chart.CCGChartParser(nl, nltk_chart.ApplicationRuleSet)
subset = [(s, t) for s in train if (t := ps.nltk_tokens(lex, parser, s.text)) is not None][:400]
for _, t in subset[:20]: list(np_.parse(t))
res = []
for rep in range(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
    fresh = Parser(lex)
    for s in warm: fresh.parse(s.text)
    oc = nc = 0.0; ow = []
    for s, toks in subset:
        c0, w0 = time.process_time(), time.perf_counter()
        fresh.parse(s.text)
        c1, w1 = time.process_time(), time.perf_counter()
        trees = list(np_.parse(toks)); {str(t.label()[0].semantics().simplify()) for t in trees}
        c2 = time.process_time()
        oc += c1 - c0; nc += c2 - c1; ow.append(w1 - w0)
    res.append((400 / oc, 400 / nc, nc / oc, 1000 * statistics.median(ow)))
    print(f"ours {400/oc:7.0f}/s  nltk {400/nc:6.0f}/s  ratio {nc/oc:5.2f}x  p50 {1000*statistics.median(ow):.3f} ms", flush=True)
print("best ratio", round(max(r[2] for r in res), 2), "median ratio", round(statistics.median(r[2] for r in res), 2))
