"""Where pyoxigraph itself crashes: one nested or chained SPARQL form at one size, in this process (run one per
process; exit by SIGSEGV = crash). `for n in 1000 3000 10000; do python bench/sparql_depth.py group $n; echo rc=$?; done`"""
import sys, pyoxigraph as ox
form, n = sys.argv[1], int(sys.argv[2])
s = ox.Store()
if form == "filter": q = "SELECT * WHERE { ?s ?p ?o FILTER(" + "("*n + "true" + ")"*n + ") }"
elif form == "group": q = "SELECT * WHERE " + "{"*n + " ?s ?p ?o " + "}"*n
elif form == "union": q = "SELECT * WHERE { " + " UNION ".join(["{?s ?p ?o}"]*n) + " }"
elif form == "optional": q = "SELECT * WHERE { ?s ?p ?o " + " ".join(["OPTIONAL {?s ?p ?o}"]*n) + " }"
elif form == "or": q = "SELECT * WHERE { ?s ?p ?o FILTER(" + " || ".join(["true"]*n) + ") }"
elif form == "plus": q = "SELECT * WHERE { ?s ?p ?o FILTER(" + " + ".join(["1"]*n) + " > 0) }"
elif form == "not": q = "SELECT * WHERE { ?s ?p ?o FILTER(" + "!"*n + "true) }"
elif form == "bgp": q = "SELECT * WHERE { " + " . ".join([f"?s{i} ?p ?o"  for i in range(n)]) + " } LIMIT 1"
elif form == "path": q = "SELECT * WHERE { ?s " + "/".join(["<http://a>"]*n) + " ?o }"
elif form == "pathparen": q = "SELECT * WHERE { ?s " + "("*n + "<http://a>" + ")"*n + " ?o }"
elif form == "values": q = "SELECT * WHERE { VALUES ?x { " + " ".join(["1"]*n) + "} }"
elif form == "upd_group": q = None; u = "DELETE { ?s ?p ?o } WHERE " + "{"*n + " ?s ?p ?o " + "}"*n
elif form == "upd_seq": q = None; u = " ; ".join(["INSERT DATA { <http://a> <http://b> 1 }"]*n)
elif form == "bnode": q = "SELECT * WHERE { ?s ?p " + "["*n + " ?p ?o " + "]"*n + " }"
elif form == "coll": q = "SELECT * WHERE { ?s ?p " + "("*n + " ?o " + ")"*n + " }"
elif form == "minus": q = "SELECT * WHERE { ?s ?p ?o " + " ".join(["MINUS {?s ?p ?o}"]*n) + " }"
try:
    if q is not None:
        r = s.query(q)
        if hasattr(r, "__iter__"): list(r)
    else:
        s.update(u)
    print("ok")
except Exception as e:
    print("err", type(e).__name__, str(e)[:80])
