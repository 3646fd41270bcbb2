/* hope-qhull's one entry point into qhull: a hull computed the way scipy.spatial runs qhull
   (qh_new_qhull with no output file, messages to a file of their own), its facets read back
   as input point ids. The Rust side declares exactly this function (src/ffi.rs); nothing else
   of qhull's API crosses the boundary, so no generated bindings are needed. */

#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "libqhull_r/qhull_ra.h"

/* Returned when the copy of the points cannot be allocated (qhull's own exit codes are 1..6). */
#define HOPE_QHULL_NO_MEMORY (-1)

/* Copies what qhull wrote to `errfile` into `message` (NUL-terminated, cut at `cap` - 1). */
static void read_messages(FILE *errfile, char *message, size_t cap) {
  size_t got = 0;
  if (cap == 0) return;
  if (errfile && fflush(errfile) == 0 && fseek(errfile, 0, SEEK_SET) == 0)
    got = fread(message, 1, cap - 1, errfile);
  message[got] = '\0';
}

/* Runs `command` (a qhull command line starting "qhull ") on `n` points of `dim` coordinates
   each (`coords`, row-major; not modified: qhull scales a copy).

   On success (0), writes to `ids`, for each facet in qhull's facet list order, its vertex
   count followed by the input point ids of its vertices in qhull's set order, and sets `*n_ids`
   to the number of values that takes; only the first `ids_cap` are written, so a caller whose
   `*n_ids` came back larger calls again with room for them. On failure, returns qhull's exit
   code (or HOPE_QHULL_NO_MEMORY) and leaves qhull's messages in `message`. */
int hope_qhull_facets(int dim, int n, const double *coords, const char *command, int *ids,
                      size_t ids_cap, size_t *n_ids, char *message, size_t message_cap) {
  qhT qh_qh;
  qhT *qh = &qh_qh;
  facetT *facet;
  vertexT *vertex, **vertexp;
  size_t k = 0;
  int curlong, totlong, exitcode;
  size_t values = (size_t)dim * (size_t)n;
  coordT *points = (coordT *)malloc(values ? values * sizeof(coordT) : sizeof(coordT));
  FILE *errfile;

  *n_ids = 0;
  if (message_cap) message[0] = '\0';
  if (!points) return HOPE_QHULL_NO_MEMORY;
  if (values) memcpy(points, coords, values * sizeof(coordT));
  /* Messages go to a file of their own; without one qhull writes them to stderr. */
  errfile = tmpfile();
  qh_zero(qh, errfile);
  exitcode = qh_new_qhull(qh, dim, n, points, False, (char *)command, NULL, errfile);
  if (!exitcode) {
    FORALLfacets {
      if (k < ids_cap) ids[k] = qh_setsize(qh, facet->vertices);
      k++;
      FOREACHvertex_(facet->vertices) {
        if (k < ids_cap) ids[k] = qh_pointid(qh, vertex->point);
        k++;
      }
    }
    *n_ids = k;
  } else {
    read_messages(errfile, message, message_cap);
  }
  qh_freeqhull(qh, !qh_ALL);
  qh_memfreeshort(qh, &curlong, &totlong);
  free(points);
  if (errfile) fclose(errfile);
  return exitcode;
}
