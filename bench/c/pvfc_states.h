/* Read a recorded state file (rows of binary64 q, dq) into a caller-provided buffer; hosted targets only. */
#ifndef PVFC_STATES_H
#define PVFC_STATES_H

#include <stdio.h>
#include <stdlib.h>

/* Returns the number of rows read (0 on error, with a message on stderr); *rows is malloc'ed. */
static long pvfc_read_states(const char *path, int width, double **rows) {
    FILE *f = fopen(path, "rb");
    long size, n;
    if (!f) {
        fprintf(stderr, "cannot open state file %s\n", path);
        return 0;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) <= 0 || fseek(f, 0, SEEK_SET) != 0) {
        fprintf(stderr, "cannot size state file %s\n", path);
        fclose(f);
        return 0;
    }
    if (size % (long)(width * sizeof(double)) != 0) {
        fprintf(stderr, "state file %s: %ld bytes is not a whole number of %d-double rows\n", path, size, width);
        fclose(f);
        return 0;
    }
    n = size / (long)(width * sizeof(double));
    *rows = (double *)malloc((size_t)size);
    if (!*rows || fread(*rows, sizeof(double), (size_t)(n * width), f) != (size_t)(n * width)) {
        fprintf(stderr, "cannot read %ld rows from %s\n", n, path);
        free(*rows);
        *rows = NULL;
        fclose(f);
        return 0;
    }
    fclose(f);
    return n;
}

#endif /* PVFC_STATES_H */
