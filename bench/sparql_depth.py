"""Where pyoxigraph itself crashes: one nested or chained SPARQL form at one size, evaluated in this process.

Run one form and size per process; an exit by SIGSEGV (rc -11 / 139) is a crash, `ok` or `err …` is not:

    for n in 1000 3000 10000; do python bench/sparql_depth.py group $n; echo rc=$?; done
"""

from __future__ import annotations

import sys

import pyoxigraph as ox


def text(form: str, n: int) -> tuple[str, bool]:
    """The query (or update, second item True) of `form` at size `n`."""
    forms = {
        "filter": ("SELECT * WHERE { ?s ?p ?o FILTER(" + "(" * n + "true" + ")" * n + ") }", False),
        "group": ("SELECT * WHERE " + "{" * n + " ?s ?p ?o " + "}" * n, False),
        "union": ("SELECT * WHERE { " + " UNION ".join(["{?s ?p ?o}"] * n) + " }", False),
        "optional": ("SELECT * WHERE { ?s ?p ?o " + " ".join(["OPTIONAL {?s ?p ?o}"] * n) + " }", False),
        "minus": ("SELECT * WHERE { ?s ?p ?o " + " ".join(["MINUS {?s ?p ?o}"] * n) + " }", False),
        "or": ("SELECT * WHERE { ?s ?p ?o FILTER(" + " || ".join(["true"] * n) + ") }", False),
        "plus": ("SELECT * WHERE { ?s ?p ?o FILTER(" + " + ".join(["1"] * n) + " > 0) }", False),
        "not": ("SELECT * WHERE { ?s ?p ?o FILTER(" + "!" * n + "true) }", False),
        "bgp": ("SELECT * WHERE { " + " . ".join(f"?s{i} ?p ?o" for i in range(n)) + " } LIMIT 1", False),
        "path": ("SELECT * WHERE { ?s " + "/".join(["<http://a>"] * n) + " ?o }", False),
        "coll": ("SELECT * WHERE { ?s ?p " + "(" * n + " ?o " + ")" * n + " }", False),
        "upd_group": ("DELETE { ?s ?p ?o } WHERE " + "{" * n + " ?s ?p ?o " + "}" * n, True),
    }
    return forms[form]


def main() -> None:
    form, n = sys.argv[1], int(sys.argv[2])
    sparql, is_update = text(form, n)
    store = ox.Store()
    try:
        if is_update:
            store.update(sparql)
        else:
            result = store.query(sparql)
            if not isinstance(result, ox.QueryBoolean):
                list(result)
        print("ok")
    except (SyntaxError, OSError, RuntimeError) as exc:
        print("err", type(exc).__name__, str(exc)[:80])


if __name__ == "__main__":
    main()
