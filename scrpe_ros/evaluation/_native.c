/* Copyright 2026 The scrpe_ros authors
 * SPDX-License-Identifier: Apache-2.0 */
/*
 * scrpe_ros.evaluation._native: the native path of the compiled model (scrpe_ros/evaluation/native.py).
 *
 * A register machine over an array of doubles that runs the flat programs Python
 * lowers from the validated tape (scrpe_ros.evaluation.native.lower), plus the finish of an
 * evaluation (Newton-Schulz polar steps, rotation log, quaternions) in the same
 * operation order as scrpe_ros.evaluation.compiled.finish_components.  The programs are data:
 * Program() checks every instruction (opcode known, operands in range for its arity,
 * results written only to working slots) before anything runs, so no input can make
 * it read or write outside its register file; a bad program is a ValueError.
 *
 * Slots of a program: [0, C) constants, [C, C + U) uniforms (values fixed per call,
 * the error-only stage), [C + U, C + U + I) inputs, then working registers up to
 * n_slots.  A batch runs the program on blocks of rows at once (each slot holds
 * `width` doubles), so the dispatch is paid once per block and the loops vectorise.
 *
 * Compile without FMA contraction and without -ffast-math: the results must be those
 * of the Python path, operation by operation (one configuration: bit for bit; a block
 * takes sin and cos from block_sincos, within an ulp of libm's).
 */
#define _GNU_SOURCE  /* sincos */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#define NPY_TARGET_VERSION NPY_1_22_API_VERSION  /* PyDataMem_SetHandler */
#include <numpy/arrayobject.h>
#include <pythread.h>

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

enum {
    OP_COPY, OP_NEG, OP_ADD, OP_MUL, OP_DIV, OP_POW, OP_SIN, OP_COS, OP_SINCOS,
    OP_MULADD, OP_MUL3, OP_COUNT
};
/*
 * The block path's own opcodes: an operation with some operands fixed (constants and
 * uniforms, the same in every row) reads those once, as scalars (Program.block).
 * Named by operand: V a row vector, S a scalar.
 */
enum {
    BOP_MUL_SV = OP_COUNT + 1, BOP_MUL_VS, BOP_MUL_SS, BOP_ADD_VS, BOP_ADD_SV,
    BOP_MULADD_VVS, BOP_MULADD_VSV, BOP_MULADD_VSS, BOP_MUL3_SVV, BOP_MUL3_SSV,
    BOP_MUL3_SVS, BOP_MUL3_SSS
};
/*
 * The one-configuration path's fused pairs (Program.one, FUSED integers per
 * instruction): an instruction and the muladd or add after it that reads its result,
 * where that result is dead afterwards; the same operations, each rounded as before.
 */
enum {
    FOP_MULADD2 = BOP_MUL3_SSS + 1,  /* d = (x + y*z) + u*w */
    FOP_MULMULADD,                   /* d = x + (y*z)*u */
    FOP_DOT2,                        /* d = x*y + z*u */
    FOP_MUL3DOT,                     /* d = ((x*y)*z) + u*w */
    FOP_ADDMULADD,                   /* d = (x + y) + z*u */
    FOP_MULADDADD,                   /* d = (x + y*z) + u */
    FOP_ADD3,                        /* d = (x + y) + z */
    FOP_MULADD1,                     /* d = x*y + z */
    FOP_COUNT
};
#define FUSED 7
/* What each operand after the destination is: unused (-1), read, or written. */
enum { NONE, READ, WRITE };
static const char ROLES[OP_COUNT][3] = {
    {READ, NONE, NONE}, {READ, NONE, NONE}, {READ, READ, NONE}, {READ, READ, NONE},
    {READ, READ, NONE}, {READ, READ, NONE}, {READ, NONE, NONE}, {READ, NONE, NONE},
    {READ, NONE, WRITE}, {READ, READ, READ}, {READ, READ, READ}};
static const char *const OP_NAMES[OP_COUNT] = {
    "copy", "neg", "add", "mul", "div", "pow", "sin", "cos", "sincos", "muladd", "mul3"};
/* Integers per instruction: opcode, destination, three operands. */
#define WIDE 5

/*
 * Loops over blocks are compiled for AVX2 as well where the compiler can (chosen at
 * load time): the same IEEE operations on wider vectors, no FMA, so the same numbers.
 */
#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__)
#define WIDE_VECTORS __attribute__((target_clones("avx2", "default")))
#else
#define WIDE_VECTORS
#endif

/* Refuse programs whose register file alone would be unreasonable. */
#define MAX_SLOTS (1 << 24)
/* Doubles per batch register file: a block of rows stays in the L2 cache. */
#define BLOCK_DOUBLES (1 << 15)
/* Rows per block at most: 64 measured best (PUMA 600, order 2: 32 pays the dispatch
 * twice as often, 128 leaves the L1 and L2 caches more). */
#define MAX_WIDTH 64

/* ------------------------------------------------------------------ Program */

typedef struct {
    PyObject_HEAD
    int32_t *code;          /* WIDE per instruction, then one OP_COUNT (the end) */
    int32_t *block;         /* the same with the block path's opcodes (BOP_...) */
    int32_t *one;           /* FUSED per instruction, pairs fused (FOP_...), the end */
    Py_ssize_t n_code;
    double *constants;
    Py_ssize_t n_const, n_uniform, n_inputs, n_slots;
    int32_t *outputs;
    Py_ssize_t n_outputs;
} Program;

static void program_dealloc(Program *self)
{
    PyMem_Free(self->code);
    PyMem_Free(self->block);
    PyMem_Free(self->one);
    PyMem_Free(self->constants);
    PyMem_Free(self->outputs);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* A sequence of Python ints as int32 (ValueError on anything else). */
static int32_t *int_array(PyObject *obj, Py_ssize_t *count, const char *what)
{
    PyObject *seq = PySequence_Fast(obj, what);
    if (seq == NULL)
        return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    int32_t *out = PyMem_Malloc((n ? n : 1) * sizeof(int32_t));
    if (out == NULL) {
        Py_DECREF(seq);
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        long v = PyLong_AsLong(PySequence_Fast_GET_ITEM(seq, i));
        if (v == -1 && PyErr_Occurred()) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "%s: item %zd is no integer", what, i);
            goto fail;
        }
        if (v < INT32_MIN || v > INT32_MAX) {
            PyErr_Format(PyExc_ValueError, "%s: item %zd out of range", what, i);
            goto fail;
        }
        out[i] = (int32_t)v;
    }
    Py_DECREF(seq);
    *count = n;
    return out;
fail:
    Py_DECREF(seq);
    PyMem_Free(out);
    return NULL;
}

/* Check the whole program; ValueError naming the first thing wrong. */
static int program_check(Program *p)
{
    Py_ssize_t fixed = p->n_const + p->n_uniform;
    if (p->n_const < 0 || p->n_uniform < 0 || p->n_inputs < 0
            || p->n_slots > MAX_SLOTS || fixed + p->n_inputs > p->n_slots) {
        PyErr_SetString(PyExc_ValueError, "program: bad slot counts");
        return -1;
    }
    for (Py_ssize_t k = 0; k < p->n_code; k++) {
        const int32_t *c = p->code + WIDE * k;
        if (c[0] < 0 || c[0] >= OP_COUNT) {
            PyErr_Format(PyExc_ValueError, "program: unknown opcode %d at instruction %zd",
                         (int)c[0], k);
            return -1;
        }
        if (c[1] < fixed || c[1] >= p->n_slots) {
            PyErr_Format(PyExc_ValueError,
                         "program: %s at instruction %zd writes slot %d, outside [%zd, %zd)",
                         OP_NAMES[c[0]], k, (int)c[1], fixed, p->n_slots);
            return -1;
        }
        for (int j = 0; j < 3; j++) {
            int role = ROLES[c[0]][j], v = c[2 + j];
            if (role == NONE ? v != -1
                    : (v < (role == WRITE ? fixed : 0) || v >= p->n_slots)) {
                PyErr_Format(PyExc_ValueError,
                             "program: %s at instruction %zd has a bad operand %d (%d) "
                             "for %zd slots", OP_NAMES[c[0]], k, j + 1, v, p->n_slots);
                return -1;
            }
        }
    }
    for (Py_ssize_t k = 0; k < p->n_outputs; k++) {
        if (p->outputs[k] < 0 || p->outputs[k] >= p->n_slots) {
            PyErr_Format(PyExc_ValueError, "program: output %zd reads slot %d of %zd",
                         k, (int)p->outputs[k], p->n_slots);
            return -1;
        }
    }
    return 0;
}

/* The block path's opcode of checked instruction c: fixed operands read as scalars. */
static int32_t block_opcode(const Program *p, const int32_t *c)
{
    Py_ssize_t fixed = p->n_const + p->n_uniform;
    int a = c[2] >= 0 && c[2] < fixed, b = c[3] >= 0 && c[3] < fixed;
    int z = c[4] >= 0 && c[4] < fixed;
    switch (c[0]) {
    case OP_MUL:
        return a && b ? BOP_MUL_SS : a ? BOP_MUL_SV : b ? BOP_MUL_VS : OP_MUL;
    case OP_ADD:
        return a && b ? OP_ADD : a ? BOP_ADD_SV : b ? BOP_ADD_VS : OP_ADD;
    case OP_MULADD:
        if (a)
            return OP_MULADD;
        return b && z ? BOP_MULADD_VSS : b ? BOP_MULADD_VSV : z ? BOP_MULADD_VVS : OP_MULADD;
    case OP_MUL3:
        if (!a)
            return OP_MUL3;
        return b && z ? BOP_MUL3_SSS : b ? BOP_MUL3_SSV : z ? BOP_MUL3_SVS : BOP_MUL3_SVV;
    }
    return c[0];
}

/*
 * Program.one of a checked program: each muladd fused with the instruction before it
 * when it reads that one's result t as the fused forms do, reads t nowhere else, and t
 * is dead after it (overwritten, or read by no later instruction and no output).
 */
static int fuse_pairs(Program *p)
{
    Py_ssize_t n = p->n_code;
    char *live = PyMem_Calloc(p->n_slots ? p->n_slots : 1, 1);
    char *dead = PyMem_Calloc(n ? n : 1, 1);   /* dest of k dead after k + 1 */
    p->one = PyMem_Malloc((FUSED * n + 1) * sizeof(int32_t));
    if (live == NULL || dead == NULL || p->one == NULL) {
        PyMem_Free(live);
        PyMem_Free(dead);
        PyErr_NoMemory();
        return -1;
    }
    for (Py_ssize_t k = 0; k < p->n_outputs; k++)
        live[p->outputs[k]] = 1;
    for (Py_ssize_t j = n - 1; j >= 0; j--) {
        const int32_t *c = p->code + WIDE * j;
        if (j > 0)
            dead[j - 1] = !live[c[1 - WIDE]];
        live[c[1]] = 0;
        if (c[0] == OP_SINCOS)
            live[c[4]] = 0;
        for (int o = 0; o < 3; o++)
            if (ROLES[c[0]][o] == READ)
                live[c[2 + o]] = 1;
    }
    Py_ssize_t m = 0;
    for (Py_ssize_t k = 0; k < n; k++, m++) {
        const int32_t *a = p->code + WIDE * k, *b = a + WIDE;
        int32_t *o = p->one + FUSED * m, t = a[1];
        int32_t f[FUSED] = {a[0], a[1], a[2], a[3], a[4], -1, -1};
        if (k + 1 < n && b[0] == OP_ADD && (dead[k] || b[1] == t) && b[2] == t
                && b[3] != t) {
            int32_t g[3][FUSED] = {
                {FOP_MULADDADD, b[1], a[2], a[3], a[4], b[3], -1},
                {FOP_ADD3, b[1], a[2], a[3], b[3], -1, -1},
                {FOP_MULADD1, b[1], a[2], a[3], b[3], -1, -1}};
            int form = a[0] == OP_MULADD ? 0 : a[0] == OP_ADD ? 1 : a[0] == OP_MUL ? 2 : -1;
            if (form >= 0)
                memcpy(f, g[form], sizeof f);
        } else if (k + 1 < n && b[0] == OP_MULADD && (dead[k] || b[1] == t)) {
            int x = b[2] == t, y = b[3] == t, z = b[4] == t;
            if (a[0] == OP_MULADD && x && !y && !z) {
                int32_t g[FUSED] = {FOP_MULADD2, b[1], a[2], a[3], a[4], b[3], b[4]};
                memcpy(f, g, sizeof f);
            } else if (a[0] == OP_MUL && y && !x && !z) {
                int32_t g[FUSED] = {FOP_MULMULADD, b[1], b[2], a[2], a[3], b[4], -1};
                memcpy(f, g, sizeof f);
            } else if (a[0] == OP_MUL && x && !y && !z) {
                int32_t g[FUSED] = {FOP_DOT2, b[1], a[2], a[3], b[3], b[4], -1};
                memcpy(f, g, sizeof f);
            } else if (a[0] == OP_MUL3 && x && !y && !z) {
                int32_t g[FUSED] = {FOP_MUL3DOT, b[1], a[2], a[3], a[4], b[3], b[4]};
                memcpy(f, g, sizeof f);
            } else if (a[0] == OP_ADD && x && !y && !z) {
                int32_t g[FUSED] = {FOP_ADDMULADD, b[1], a[2], a[3], b[3], b[4], -1};
                memcpy(f, g, sizeof f);
            }
        }
        if (f[0] != a[0])
            k++;                /* the pair is one instruction */
        memcpy(o, f, sizeof f);
    }
    p->one[FUSED * m] = OP_COUNT;
    PyMem_Free(live);
    PyMem_Free(dead);
    return 0;
}

static PyObject *program_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"code", "constants", "uniforms", "inputs", "slots",
                            "outputs", NULL};
    PyObject *code, *constants, *outputs;
    Py_ssize_t n_uniform, n_inputs, n_slots;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOnnnO", names, &code, &constants,
                                     &n_uniform, &n_inputs, &n_slots, &outputs))
        return NULL;
    Program *p = (Program *)type->tp_alloc(type, 0);
    if (p == NULL)
        return NULL;
    p->n_uniform = n_uniform;
    p->n_inputs = n_inputs;
    p->n_slots = n_slots;
    Py_ssize_t n_code;
    p->code = int_array(code, &n_code, "program code");
    if (p->code == NULL)
        goto fail;
    if (n_code % WIDE) {
        PyErr_SetString(PyExc_ValueError, "program code: 5 integers per instruction");
        goto fail;
    }
    p->n_code = n_code / WIDE;
    /* The end marker the threaded interpreter stops at (room for it below). */
    int32_t *ended = PyMem_Realloc(p->code, (n_code + 1) * sizeof(int32_t));
    if (ended == NULL) {
        PyErr_NoMemory();
        goto fail;
    }
    p->code = ended;
    p->code[n_code] = OP_COUNT;
    p->outputs = int_array(outputs, &p->n_outputs, "program outputs");
    if (p->outputs == NULL)
        goto fail;
    PyObject *seq = PySequence_Fast(constants, "program constants");
    if (seq == NULL)
        goto fail;
    p->n_const = PySequence_Fast_GET_SIZE(seq);
    p->constants = PyMem_Malloc((p->n_const ? p->n_const : 1) * sizeof(double));
    if (p->constants == NULL) {
        Py_DECREF(seq);
        PyErr_NoMemory();
        goto fail;
    }
    for (Py_ssize_t i = 0; i < p->n_const; i++) {
        PyObject *item = PySequence_Fast_GET_ITEM(seq, i);
        if (!PyFloat_Check(item)) {
            Py_DECREF(seq);
            PyErr_Format(PyExc_ValueError, "program constants: item %zd is no float", i);
            goto fail;
        }
        p->constants[i] = PyFloat_AS_DOUBLE(item);
    }
    Py_DECREF(seq);
    if (program_check(p) < 0)
        goto fail;
    p->block = PyMem_Malloc((n_code + 1) * sizeof(int32_t));
    if (p->block == NULL) {
        PyErr_NoMemory();
        goto fail;
    }
    memcpy(p->block, p->code, (n_code + 1) * sizeof(int32_t));
    for (Py_ssize_t k = 0; k < p->n_code; k++)
        p->block[WIDE * k] = block_opcode(p, p->code + WIDE * k);
    if (fuse_pairs(p) < 0)
        goto fail;
    return (PyObject *)p;
fail:
    Py_DECREF(p);
    return NULL;
}

static PyObject *program_get_slots(Program *self, void *closure)
{
    return PyLong_FromSsize_t(self->n_slots);
}

static PyObject *program_get_length(Program *self, void *closure)
{
    return PyLong_FromSsize_t(self->n_code);
}

static PyGetSetDef program_getset[] = {
    {"slots", (getter)program_get_slots, NULL, "Size of the register file.", NULL},
    {"length", (getter)program_get_length, NULL, "Count of instructions.", NULL},
    {NULL}
};

static PyTypeObject ProgramType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "scrpe_ros.evaluation._native.Program",
    .tp_basicsize = sizeof(Program),
    .tp_dealloc = (destructor)program_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Program(code, constants, uniforms, inputs, slots, outputs): a checked "
              "flat program.",
    .tp_new = program_new,
    .tp_getset = program_getset,
};

/* ------------------------------------------------------------ sin and cos */

/*
 * sin and cos of a block of arguments in plain IEEE operations the compiler
 * vectorises (no libm call in the loop, no FMA: the same bits scalar or AVX2).  The
 * reduction and kernels are FreeBSD msun's (__ieee754_rem_pio2's medium range with
 * its second step always taken, __kernel_sin and __kernel_cos), accurate to under
 * one ulp.  Arguments outside [2^-26, 2^19] in magnitude (tiny, huge, infinite, NaN)
 * and those within 2^-40 |x| of a multiple of pi/2 (where the reduction would need
 * its third step) are marked and then computed by libm's sincos: there the results
 * are libm's exactly.
 */
static const double TRIG_ROUND = 0x1.8p52;              /* rint by adding, subtracting */
static const double TRIG_INVPIO2 = 6.36619772367581382433e-01;  /* 0x3FE45F30 6DC9C883 */
static const double TRIG_PIO2_1 = 1.57079632673412561417e+00;   /* first 33 bits of pi/2 */
static const double TRIG_PIO2_2 = 6.07710050630396597660e-11;   /* second 33 bits */
static const double TRIG_PIO2_2T = 2.02226624879595063154e-21;  /* pi/2 - PIO2_1 - PIO2_2 */
static const double TRIG_S1 = -1.66666666666666324348e-01, TRIG_S2 = 8.33333333332248946124e-03,
    TRIG_S3 = -1.98412698298579493134e-04, TRIG_S4 = 2.75573137070700676789e-06,
    TRIG_S5 = -2.50507602534068634195e-08, TRIG_S6 = 1.58969099521155010221e-10;
static const double TRIG_C1 = 4.16666666666666019037e-02, TRIG_C2 = -1.38888888888741095749e-03,
    TRIG_C3 = 2.48015872894767294178e-05, TRIG_C4 = -2.75573143513906633035e-07,
    TRIG_C5 = 2.08757232129817482790e-09, TRIG_C6 = -1.13596475577881948265e-11;
#define TRIG_LOW 0x1p-26
#define TRIG_HIGH 0x1p19

static inline __attribute__((always_inline)) uint64_t bits_of(double v)
{
    uint64_t b;
    memcpy(&b, &v, sizeof b);
    return b;
}

static inline __attribute__((always_inline)) double double_of(uint64_t b)
{
    double v;
    memcpy(&v, &b, sizeof v);
    return v;
}

/* sin and cos of x[0..n) into s and c (which must not overlap x), n <= MAX_WIDTH. */
static inline __attribute__((always_inline)) void
block_sincos(const double *x, double *restrict s, double *restrict c, Py_ssize_t n)
{
    uint64_t marked = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double v = x[i], a = fabs(v);
        double k = v * TRIG_INVPIO2 + TRIG_ROUND;
        uint64_t quadrant = bits_of(k);
        double fn = k - TRIG_ROUND;
        double t = v - fn * TRIG_PIO2_1;            /* exact */
        double w = fn * TRIG_PIO2_2;                /* exact */
        double r = t - w;
        w = fn * TRIG_PIO2_2T - ((t - r) - w);
        double y0 = r - w;
        double y1 = (r - y0) - w;
        double z = y0 * y0, cube = z * y0;
        double poly = TRIG_S2 + z * (TRIG_S3 + z * (TRIG_S4 + z * (TRIG_S5 + z * TRIG_S6)));
        double ks = y0 - ((z * (0.5 * y1 - cube * poly) - y1) - cube * TRIG_S1);
        double z2 = z * z;
        double rc = z * (TRIG_C1 + z * (TRIG_C2 + z * TRIG_C3))
                    + z2 * z2 * (TRIG_C4 + z * (TRIG_C5 + z * TRIG_C6));
        double hz = 0.5 * z, one = 1.0 - hz;
        double kc = one + (((1.0 - one) - hz) + (z * rc - y0 * y1));
        uint64_t swap = 0 - (quadrant & 1), sb = bits_of(ks), cb = bits_of(kc);
        uint64_t sine = (cb & swap) | (sb & ~swap), cosine = (sb & swap) | (cb & ~swap);
        sine ^= (quadrant & 2) << 62;
        cosine ^= ((quadrant + 1) & 2) << 62;
        /* All ones where the kernel holds (no short-circuit: the loop vectorises). */
        uint64_t keep = (uint64_t)0 - (uint64_t)((a >= TRIG_LOW) & (a <= TRIG_HIGH)
                                                 & (fabs(y0) >= a * 0x1p-40));
        s[i] = double_of((sine & keep) | (~keep & UINT64_C(0x7ff8000000000000)));
        c[i] = double_of(cosine);
        marked |= ~keep;
    }
    if (marked)
        for (Py_ssize_t i = 0; i < n; i++)
            if (isnan(s[i]))
                sincos(x[i], s + i, c + i);
}

/* block_sincos over n values, block by block (for _native.sincos, the tests). */
WIDE_VECTORS static void sincos_values(const double *x, double *s, double *c, Py_ssize_t n)
{
    double sines[MAX_WIDTH], cosines[MAX_WIDTH];
    for (Py_ssize_t start = 0; start < n; start += MAX_WIDTH) {
        Py_ssize_t count = n - start < MAX_WIDTH ? n - start : MAX_WIDTH;
        block_sincos(x + start, sines, cosines, count);
        memcpy(s + start, sines, count * sizeof(double));
        memcpy(c + start, cosines, count * sizeof(double));
    }
}

/* ---------------------------------------------------------------- execution */

/*
 * One instruction per element of a block of `width` rows (slot k at r + k * width);
 * the block opcodes read their scalar operands from `u`, a scalar register file of the
 * same program (its constants and uniforms: a few cache lines, not one a slot).
 */
static inline __attribute__((always_inline)) void
execute_block(const Program *p, double *r, const Py_ssize_t width, const double *u)
{
    const int32_t *c = p->block, *end = p->block + WIDE * p->n_code;
    double sines[MAX_WIDTH], cosines[MAX_WIDTH];
    for (; c < end; c += WIDE) {
        double *d = r + c[1] * width;
        const double *x = r + c[2] * width;
        const double *y = r + (c[3] < 0 ? 0 : c[3]) * width;
        double *z = r + (c[4] < 0 ? 0 : c[4]) * width;
        double a, b;
        Py_ssize_t i;
        switch (c[0]) {
        case OP_COPY: for (i = 0; i < width; i++) d[i] = x[i]; break;
        case OP_NEG: for (i = 0; i < width; i++) d[i] = -x[i]; break;
        case OP_ADD: for (i = 0; i < width; i++) d[i] = x[i] + y[i]; break;
        case OP_MUL: for (i = 0; i < width; i++) d[i] = x[i] * y[i]; break;
        case OP_DIV: for (i = 0; i < width; i++) d[i] = x[i] / y[i]; break;
        case OP_POW: for (i = 0; i < width; i++) d[i] = pow(x[i], y[i]); break;
        case OP_SIN: case OP_COS: case OP_SINCOS:
            block_sincos(x, sines, cosines, width);
            memcpy(d, c[0] == OP_COS ? cosines : sines, width * sizeof(double));
            if (c[0] == OP_SINCOS)
                memcpy(z, cosines, width * sizeof(double));
            break;
        case OP_MULADD: for (i = 0; i < width; i++) d[i] = x[i] + y[i] * z[i]; break;
        case OP_MUL3: for (i = 0; i < width; i++) d[i] = (x[i] * y[i]) * z[i]; break;
        /* Scalar operands: the fixed slots of the scalar register file u. */
        case BOP_MUL_SV: a = u[c[2]]; for (i = 0; i < width; i++) d[i] = a * y[i]; break;
        case BOP_MUL_VS: b = u[c[3]]; for (i = 0; i < width; i++) d[i] = x[i] * b; break;
        case BOP_MUL_SS: a = u[c[2]] * u[c[3]]; for (i = 0; i < width; i++) d[i] = a; break;
        case BOP_ADD_VS: b = u[c[3]]; for (i = 0; i < width; i++) d[i] = x[i] + b; break;
        case BOP_ADD_SV: a = u[c[2]]; for (i = 0; i < width; i++) d[i] = a + y[i]; break;
        case BOP_MULADD_VVS:
            b = u[c[4]]; for (i = 0; i < width; i++) d[i] = x[i] + y[i] * b; break;
        case BOP_MULADD_VSV:
            b = u[c[3]]; for (i = 0; i < width; i++) d[i] = x[i] + b * z[i]; break;
        case BOP_MULADD_VSS:
            b = u[c[3]] * u[c[4]]; for (i = 0; i < width; i++) d[i] = x[i] + b; break;
        case BOP_MUL3_SVV:
            a = u[c[2]]; for (i = 0; i < width; i++) d[i] = (a * y[i]) * z[i]; break;
        case BOP_MUL3_SSV:
            a = u[c[2]] * u[c[3]]; for (i = 0; i < width; i++) d[i] = a * z[i]; break;
        case BOP_MUL3_SVS:
            a = u[c[2]]; b = u[c[4]];
            for (i = 0; i < width; i++) d[i] = (a * y[i]) * b;
            break;
        case BOP_MUL3_SSS:
            a = (u[c[2]] * u[c[3]]) * u[c[4]]; for (i = 0; i < width; i++) d[i] = a; break;
        }
    }
}

/* A full block (MAX_WIDTH rows), vectorised. */
WIDE_VECTORS static void execute_full_block(const Program *p, double *r, const double *u)
{
    execute_block(p, r, MAX_WIDTH, u);
}

/* A block of any width (a short batch, a large program), vectorised too. */
WIDE_VECTORS static void execute_any_block(const Program *p, double *r, Py_ssize_t width,
                                           const double *u)
{
    execute_block(p, r, width, u);
}

/* One configuration: threaded dispatch (each instruction jumps to the next). */
static void execute_one(const Program *p, double *r)
{
    static const void *const labels[FOP_COUNT] = {
        [OP_COPY] = &&copy, [OP_NEG] = &&neg, [OP_ADD] = &&add, [OP_MUL] = &&mul,
        [OP_DIV] = &&div, [OP_POW] = &&pow_, [OP_SIN] = &&sin_, [OP_COS] = &&cos_,
        [OP_SINCOS] = &&sincos_, [OP_MULADD] = &&muladd, [OP_MUL3] = &&mul3,
        [OP_COUNT] = &&end, [FOP_MULADD2] = &&muladd2, [FOP_MULMULADD] = &&mulmuladd,
        [FOP_DOT2] = &&dot2, [FOP_MUL3DOT] = &&mul3dot, [FOP_ADDMULADD] = &&addmuladd,
        [FOP_MULADDADD] = &&muladdadd, [FOP_ADD3] = &&add3, [FOP_MULADD1] = &&muladd1};
    const int32_t *c = p->one;
#define NEXT c += FUSED; goto *labels[c[0]]
    goto *labels[c[0]];
copy: r[c[1]] = r[c[2]]; NEXT;
neg: r[c[1]] = -r[c[2]]; NEXT;
add: r[c[1]] = r[c[2]] + r[c[3]]; NEXT;
mul: r[c[1]] = r[c[2]] * r[c[3]]; NEXT;
div: r[c[1]] = r[c[2]] / r[c[3]]; NEXT;
pow_: r[c[1]] = pow(r[c[2]], r[c[3]]); NEXT;
sin_: r[c[1]] = sin(r[c[2]]); NEXT;
cos_: r[c[1]] = cos(r[c[2]]); NEXT;
sincos_: sincos(r[c[2]], r + c[1], r + c[4]); NEXT;
muladd: r[c[1]] = r[c[2]] + r[c[3]] * r[c[4]]; NEXT;
mul3: r[c[1]] = (r[c[2]] * r[c[3]]) * r[c[4]]; NEXT;
muladd2: r[c[1]] = (r[c[2]] + r[c[3]] * r[c[4]]) + r[c[5]] * r[c[6]]; NEXT;
mulmuladd: r[c[1]] = r[c[2]] + (r[c[3]] * r[c[4]]) * r[c[5]]; NEXT;
dot2: r[c[1]] = r[c[2]] * r[c[3]] + r[c[4]] * r[c[5]]; NEXT;
mul3dot: r[c[1]] = ((r[c[2]] * r[c[3]]) * r[c[4]]) + r[c[5]] * r[c[6]]; NEXT;
addmuladd: r[c[1]] = (r[c[2]] + r[c[3]]) + r[c[4]] * r[c[5]]; NEXT;
muladdadd: r[c[1]] = (r[c[2]] + r[c[3]] * r[c[4]]) + r[c[5]]; NEXT;
add3: r[c[1]] = (r[c[2]] + r[c[3]]) + r[c[4]]; NEXT;
muladd1: r[c[1]] = r[c[2]] * r[c[3]] + r[c[4]]; NEXT;
end:
    return;
#undef NEXT
}

/* A register file of `width` doubles per slot, constants and uniforms filled. */
static double *registers(const Program *p, const double *uniforms, Py_ssize_t width)
{
    double *r = PyMem_Calloc(p->n_slots * width, sizeof(double));
    if (r == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t k = 0; k < p->n_const + p->n_uniform; k++) {
        double v = k < p->n_const ? p->constants[k]
                   : uniforms != NULL ? uniforms[k - p->n_const] : 0.0;
        for (Py_ssize_t i = 0; i < width; i++)
            r[k * width + i] = v;
    }
    return r;
}

/* ------------------------------------------------------------------- finish */

/*
 * scrpe_ros.evaluation.compiled.finish_components, the same operations in order, on `n` rows at
 * once: T[k] and D[k] point to the n values of top-row entry k of the nominal pose and
 * of dT.  Three loops, so that the two without atan2 vectorise.
 */
typedef struct {
    double x[9][MAX_WIDTH];     /* corrected rotation, row-major */
    double v[3][MAX_WIDTH], s[MAX_WIDTH], c[MAX_WIDTH];
    double w[3][MAX_WIDTH], position[MAX_WIDTH], orientation[MAX_WIDTH];
} Finished;

WIDE_VECTORS static void finish(const double *const *T, const double *const *D,
                                Py_ssize_t n, Finished *restrict f)
{
    const double *T0 = T[0], *T1 = T[1], *T2 = T[2], *T4 = T[4], *T5 = T[5];
    const double *T6 = T[6], *T8 = T[8], *T9 = T[9], *T10 = T[10];
    const double *D0 = D[0], *D1 = D[1], *D2 = D[2], *D4 = D[4], *D5 = D[5];
    const double *D6 = D[6], *D8 = D[8], *D9 = D[9], *D10 = D[10];
    const double *D3 = D[3], *D7 = D[7], *D11 = D[11];
    for (Py_ssize_t i = 0; i < n; i++) {
        double x00 = T0[i] + D0[i], x01 = T1[i] + D1[i], x02 = T2[i] + D2[i];
        double x10 = T4[i] + D4[i], x11 = T5[i] + D5[i], x12 = T6[i] + D6[i];
        double x20 = T8[i] + D8[i], x21 = T9[i] + D9[i], x22 = T10[i] + D10[i];
        for (int step = 0; step < 3; step++) {
            double y00 = 1.5 - 0.5 * (x00 * x00 + x10 * x10 + x20 * x20);
            double y11 = 1.5 - 0.5 * (x01 * x01 + x11 * x11 + x21 * x21);
            double y22 = 1.5 - 0.5 * (x02 * x02 + x12 * x12 + x22 * x22);
            double y01 = -0.5 * (x00 * x01 + x10 * x11 + x20 * x21);
            double y02 = -0.5 * (x00 * x02 + x10 * x12 + x20 * x22);
            double y12 = -0.5 * (x01 * x02 + x11 * x12 + x21 * x22);
            double n00 = x00 * y00 + x01 * y01 + x02 * y02;
            double n01 = x00 * y01 + x01 * y11 + x02 * y12;
            double n02 = x00 * y02 + x01 * y12 + x02 * y22;
            double n10 = x10 * y00 + x11 * y01 + x12 * y02;
            double n11 = x10 * y01 + x11 * y11 + x12 * y12;
            double n12 = x10 * y02 + x11 * y12 + x12 * y22;
            double n20 = x20 * y00 + x21 * y01 + x22 * y02;
            double n21 = x20 * y01 + x21 * y11 + x22 * y12;
            double n22 = x20 * y02 + x21 * y12 + x22 * y22;
            x00 = n00; x01 = n01; x02 = n02;
            x10 = n10; x11 = n11; x12 = n12;
            x20 = n20; x21 = n21; x22 = n22;
        }
        /* relative = corrected R @ nominal R^T: rel[i][j] = row i of C . row j of R */
        double rel01 = x00 * T4[i] + x01 * T5[i] + x02 * T6[i];
        double rel02 = x00 * T8[i] + x01 * T9[i] + x02 * T10[i];
        double rel10 = x10 * T0[i] + x11 * T1[i] + x12 * T2[i];
        double rel12 = x10 * T8[i] + x11 * T9[i] + x12 * T10[i];
        double rel20 = x20 * T0[i] + x21 * T1[i] + x22 * T2[i];
        double rel21 = x20 * T4[i] + x21 * T5[i] + x22 * T6[i];
        double trace = ((x00 * T0[i] + x01 * T1[i] + x02 * T2[i])
                        + (x10 * T4[i] + x11 * T5[i] + x12 * T6[i]))
                       + (x20 * T8[i] + x21 * T9[i] + x22 * T10[i]);
        double v0 = 0.5 * (rel21 - rel12), v1 = 0.5 * (rel02 - rel20);
        double v2 = 0.5 * (rel10 - rel01);
        f->x[0][i] = x00; f->x[1][i] = x01; f->x[2][i] = x02;
        f->x[3][i] = x10; f->x[4][i] = x11; f->x[5][i] = x12;
        f->x[6][i] = x20; f->x[7][i] = x21; f->x[8][i] = x22;
        f->v[0][i] = v0; f->v[1][i] = v1; f->v[2][i] = v2;
        f->s[i] = sqrt(v0 * v0 + v1 * v1 + v2 * v2);
        f->c[i] = 0.5 * (trace - 1.0);
    }
    for (Py_ssize_t i = 0; i < n; i++)
        f->c[i] = atan2(f->s[i], f->c[i]);
    for (Py_ssize_t i = 0; i < n; i++) {
        double factor = f->s[i] > 1e-300 ? f->c[i] / f->s[i] : 1.0;
        double w0 = f->v[0][i] * factor, w1 = f->v[1][i] * factor;
        double w2 = f->v[2][i] * factor;
        f->w[0][i] = w0; f->w[1][i] = w1; f->w[2][i] = w2;
        f->position[i] = sqrt(D3[i] * D3[i] + D7[i] * D7[i] + D11[i] * D11[i]);
        f->orientation[i] = sqrt(w0 * w0 + w1 * w1 + w2 * w2);
    }
}

/* The corrected top rows (12) of row i of a finish. */
static void corrected_rows(const Finished *f, const double *const *T,
                           const double *const *D, Py_ssize_t i, double *to)
{
    for (int row = 0; row < 3; row++) {
        for (int col = 0; col < 3; col++)
            to[4 * row + col] = f->x[3 * row + col][i];
        to[4 * row + 3] = T[4 * row + 3][i] + D[4 * row + 3][i];
    }
}

static double clamp0(double v) { return 0.0 > v ? 0.0 : v; }  /* Python's max(v, 0.0) */

/* scrpe_ros.model.rotations.quaternion_from_entries of the top rows M (12, row-major). */
static void quaternion(const double *M, double *q)
{
    double m00 = M[0], m01 = M[1], m02 = M[2], m10 = M[4], m11 = M[5], m12 = M[6];
    double m20 = M[8], m21 = M[9], m22 = M[10];
    double trace = m00 + m11 + m22, r, x, y, z, w;
    if (trace >= m00 && trace >= m11 && trace >= m22) {
        r = 2.0 * sqrt(clamp0(1.0 + trace));
        x = (m21 - m12) / r; y = (m02 - m20) / r; z = (m10 - m01) / r; w = 0.25 * r;
    } else if (m00 >= m11 && m00 >= m22) {
        r = 2.0 * sqrt(clamp0(1.0 + m00 - m11 - m22));
        x = 0.25 * r; y = (m01 + m10) / r; z = (m02 + m20) / r; w = (m21 - m12) / r;
    } else if (m11 >= m22) {
        r = 2.0 * sqrt(clamp0(1.0 - m00 + m11 - m22));
        x = (m01 + m10) / r; y = 0.25 * r; z = (m12 + m21) / r; w = (m02 - m20) / r;
    } else {
        r = 2.0 * sqrt(clamp0(1.0 - m00 - m11 + m22));
        x = (m02 + m20) / r; y = (m12 + m21) / r; z = 0.25 * r; w = (m10 - m01) / r;
    }
    double n = sqrt(x * x + y * y + z * z + w * w);
    if (w < 0) n = -n;  /* rotations.Arithmetic.signed */
    q[0] = x / n; q[1] = y / n; q[2] = z / n; q[3] = w / n;
}

/* -------------------------------------------------------------------- Model */

enum { KIND_OUTPUTS, KIND_POSE };

typedef struct {
    PyObject_HEAD
    Program *early, *late;
    int kind;
    Py_ssize_t n_joints, n_errors;
    PyObject *joints;       /* Python: q -> checked array, or raise (one message) */
    PyObject *errors;       /* Python: errors -> full vector, or raise */
    PyObject *zero;         /* errors(None): the zero error vector */
    Py_ssize_t link_rows, link_columns;  /* errors of this shape: the first entries */
    double *early_regs;     /* scalar register file of the early program */
    double *regs;           /* scalar register file of the late program */
    double *last_errors;
    int have_errors;
} Model;

static void model_dealloc(Model *self)
{
    Py_XDECREF(self->early);
    Py_XDECREF(self->late);
    Py_XDECREF(self->joints);
    Py_XDECREF(self->errors);
    Py_XDECREF(self->zero);
    PyMem_Free(self->early_regs);
    PyMem_Free(self->regs);
    PyMem_Free(self->last_errors);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyArrayObject *error_array(Model *m, PyObject *errors);

static PyObject *model_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"early", "late", "pose", "joints", "errors", "link_shape",
                            NULL};
    Program *early, *late;
    int pose;
    PyObject *joints, *errors;
    Py_ssize_t link_rows = 0, link_columns = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!O!pOO|(nn)", names, &ProgramType,
                                     &early, &ProgramType, &late, &pose, &joints, &errors,
                                     &link_rows, &link_columns))
        return NULL;
    if (link_rows < 0 || link_columns < 0
            || link_rows * link_columns > early->n_inputs) {
        PyErr_SetString(PyExc_ValueError, "model: link_shape larger than the error vector");
        return NULL;
    }
    if (early->n_uniform != 0 || late->n_uniform != early->n_outputs) {
        PyErr_SetString(PyExc_ValueError,
                        "model: the late program's uniforms must be the early outputs");
        return NULL;
    }
    if (pose && late->n_outputs != 24) {
        PyErr_SetString(PyExc_ValueError, "model: a pose program has 24 outputs");
        return NULL;
    }
    Model *m = (Model *)type->tp_alloc(type, 0);
    if (m == NULL)
        return NULL;
    Py_INCREF(early);
    Py_INCREF(late);
    Py_INCREF(joints);
    Py_INCREF(errors);
    m->early = early;
    m->late = late;
    m->kind = pose ? KIND_POSE : KIND_OUTPUTS;
    m->joints = joints;
    m->errors = errors;
    m->n_joints = late->n_inputs;
    m->n_errors = early->n_inputs;
    m->link_rows = link_rows;
    m->link_columns = link_columns;
    m->early_regs = registers(early, NULL, 1);
    m->regs = registers(late, NULL, 1);
    m->last_errors = PyMem_Calloc(m->n_errors ? m->n_errors : 1, sizeof(double));
    if (m->early_regs == NULL || m->regs == NULL || m->last_errors == NULL) {
        Py_DECREF(m);
        return PyErr_NoMemory();
    }
    m->zero = Py_None;  /* error_array() calls errors(None) once, the first time */
    Py_INCREF(Py_None);
    PyObject *zero = (PyObject *)error_array(m, Py_None);
    Py_SETREF(m->zero, zero);
    if (zero == NULL) {
        Py_DECREF(m);
        return NULL;
    }
    return (PyObject *)m;
}

/* Make the uniforms of the late program those of `e` (n_errors doubles). */
static void model_stage(Model *m, const double *e)
{
    size_t bytes = m->n_errors * sizeof(double);
    if (m->have_errors && memcmp(e, m->last_errors, bytes) == 0)
        return;
    const Program *p = m->early;
    memcpy(m->early_regs + p->n_const, e, bytes);
    execute_one(p, m->early_regs);
    for (Py_ssize_t k = 0; k < p->n_outputs; k++)
        m->regs[m->late->n_const + k] = m->early_regs[p->outputs[k]];
    memcpy(m->last_errors, e, bytes);
    m->have_errors = 1;
}

/* The full error vector of `errors` as a new reference to a C-contiguous array. */
static int plain_doubles(PyArrayObject *a)
{
    return PyArray_TYPE(a) == NPY_DOUBLE && PyArray_IS_C_CONTIGUOUS(a)
           && PyArray_ISALIGNED(a) && PyArray_ISNOTSWAPPED(a);
}

static PyArrayObject *error_array(Model *m, PyObject *errors)
{
    if (errors == Py_None && m->zero != Py_None)
        errors = m->zero;
    if (PyArray_CheckExact(errors)) {
        PyArrayObject *a = (PyArrayObject *)errors;
        if (plain_doubles(a) && PyArray_NDIM(a) == 1 && PyArray_DIM(a, 0) == m->n_errors) {
            Py_INCREF(a);
            return a;
        }
    }
    PyObject *full = PyObject_CallOneArg(m->errors, errors);
    if (full == NULL)
        return NULL;
    PyArrayObject *a = (PyArrayObject *)PyArray_FROM_OTF(full, NPY_DOUBLE,
                                                         NPY_ARRAY_IN_ARRAY);
    Py_DECREF(full);
    if (a != NULL && (PyArray_NDIM(a) != 1 || PyArray_DIM(a, 0) != m->n_errors)) {
        Py_DECREF(a);
        PyErr_SetString(PyExc_ValueError, "model: the error vector has the wrong size");
        return NULL;
    }
    return a;
}

/* Whether the n doubles at v are all finite. */
static int all_finite(const double *v, Py_ssize_t n)
{
    for (Py_ssize_t i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/*
 * The joint values as a new reference to a C-contiguous (N,) or (M, N) array.
 * Arrays of real numbers of that shape with finite values are cast here, once (a
 * float64 C-contiguous one taken as it is); anything else goes through Python
 * (compiled.joint_array: the one rule and its messages).
 */
static int real_array(PyObject *obj)
{
    if (!PyArray_CheckExact(obj))
        return 0;
    PyArrayObject *a = (PyArrayObject *)obj;
    return PyArray_ISBOOL(a) || PyArray_ISINTEGER(a) || PyArray_ISFLOAT(a);
}

/*
 * Real numbers (bool, integer, float) as a C-contiguous array of doubles: a new
 * reference (`obj` itself when it is one), cast as astype(float) casts.
 */
static PyArrayObject *as_doubles(PyObject *obj)
{
    return (PyArrayObject *)PyArray_FROM_OTF(obj, NPY_DOUBLE,
                                             NPY_ARRAY_IN_ARRAY | NPY_ARRAY_FORCECAST);
}

static PyArrayObject *joint_array(Model *m, PyObject *q)
{
    if (real_array(q)) {
        PyArrayObject *a = as_doubles(q);
        if (a == NULL)
            return NULL;
        int nd = PyArray_NDIM(a);
        if ((nd == 1 || nd == 2) && PyArray_DIM(a, nd - 1) == m->n_joints
                && all_finite(PyArray_DATA(a), PyArray_SIZE(a)))
            return a;
        Py_DECREF(a);
    }
    PyObject *checked = PyObject_CallOneArg(m->joints, q);
    if (checked == NULL)
        return NULL;
    PyArrayObject *a = (PyArrayObject *)PyArray_FROM_OTF(checked, NPY_DOUBLE,
                                                         NPY_ARRAY_IN_ARRAY);
    Py_DECREF(checked);
    if (a == NULL)
        return NULL;
    int nd = PyArray_NDIM(a);
    if ((nd == 1 || nd == 2) && PyArray_DIM(a, nd - 1) == m->n_joints
            && all_finite(PyArray_DATA(a), PyArray_SIZE(a)))
        return a;
    Py_DECREF(a);
    PyErr_SetString(PyExc_ValueError, "model: joint values of the wrong shape");
    return NULL;
}

/* Read n exact floats of a list or tuple into `to`; 0 if q is not that. */
static int exact_floats(PyObject *q, Py_ssize_t n, double *to)
{
    if (!(PyList_CheckExact(q) || PyTuple_CheckExact(q)) || PySequence_Fast_GET_SIZE(q) != n)
        return 0;
    PyObject **items = PySequence_Fast_ITEMS(q);
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!PyFloat_CheckExact(items[i]))
            return 0;
        to[i] = PyFloat_AS_DOUBLE(items[i]);
    }
    return 1;
}

/*
 * Read one configuration of n values into `to` with no allocation: a list or tuple
 * of floats, or an (n,) array of float64 or float32 of any stride (a row or a
 * column of a 2D array, a view); 0 if q is not one of those.
 */
static int read_one(PyObject *q, Py_ssize_t n, double *to)
{
    if (exact_floats(q, n, to))
        return 1;
    if (!PyArray_CheckExact(q))
        return 0;
    PyArrayObject *a = (PyArrayObject *)q;
    int type = PyArray_TYPE(a);
    if (PyArray_NDIM(a) != 1 || PyArray_DIM(a, 0) != n || !PyArray_ISALIGNED(a)
            || !PyArray_ISNOTSWAPPED(a) || (type != NPY_DOUBLE && type != NPY_FLOAT))
        return 0;
    const char *data = PyArray_DATA(a);
    npy_intp stride = PyArray_STRIDE(a, 0);
    if (type == NPY_DOUBLE)
        for (Py_ssize_t i = 0; i < n; i++)
            to[i] = *(const double *)(data + i * stride);
    else
        for (Py_ssize_t i = 0; i < n; i++)
            to[i] = (double)*(const float *)(data + i * stride);
    return 1;
}

/*
 * Read `errors` as the full error vector into `to` (n_errors doubles), as the
 * layout's vector() makes it: the full vector (n_errors,) or the link errors alone
 * (link_rows, link_columns) with zero base and tool, as a list or tuple of floats
 * (of lists or tuples for the links) or an array of real numbers (cast once, here).
 * 1 if read; 0 if errors is none of those (Python gives the answer, or the message);
 * -1 on an error set.
 */
static int read_errors(Model *m, PyObject *errors, double *to)
{
    Py_ssize_t n = m->n_errors, rows = m->link_rows, columns = m->link_columns;
    if (exact_floats(errors, n, to))
        return 1;
    if ((PyList_CheckExact(errors) || PyTuple_CheckExact(errors)) && rows > 0
            && PySequence_Fast_GET_SIZE(errors) == rows) {
        PyObject **items = PySequence_Fast_ITEMS(errors);
        memset(to, 0, n * sizeof(double));
        for (Py_ssize_t i = 0; i < rows; i++)
            if (!exact_floats(items[i], columns, to + i * columns))
                return 0;
        return 1;
    }
    if (!real_array(errors))
        return 0;
    PyArrayObject *a = (PyArrayObject *)errors;
    int full = PyArray_NDIM(a) == 1 && PyArray_DIM(a, 0) == n;
    int links = rows > 0 && PyArray_NDIM(a) == 2 && PyArray_DIM(a, 0) == rows
                && PyArray_DIM(a, 1) == columns;
    if (!full && !links)
        return 0;
    PyArrayObject *d = as_doubles(errors);
    if (d == NULL)
        return -1;
    if (links)
        memset(to, 0, n * sizeof(double));
    memcpy(to, PyArray_DATA(d), (full ? n : rows * columns) * sizeof(double));
    Py_DECREF(d);
    return 1;
}

/* Doubles of a call's own buffer on the stack (one configuration, the errors). */
#define LOCAL_DOUBLES 256

/*
 * The inputs of one call.  Converting them may run Python code (and so another
 * thread); the stage is set from `e` in model_run, right before the program runs,
 * with no Python code in between.  `buffer` holds what was read here: one
 * configuration (n_joints) and the error vector (n_errors).
 */
typedef struct {
    PyArrayObject *q, *e;   /* arrays held while the call runs, or NULL */
    const double *qdata;    /* (rows, N) or (N,) */
    int q_nd;
    Py_ssize_t rows;
    const double *edata;    /* the full error vector */
    double *buffer;         /* `local`, or allocated for a large robot */
    double local[LOCAL_DOUBLES];
} Call;

static void call_done(Call *call)
{
    Py_XDECREF(call->q);
    Py_XDECREF(call->e);
    if (call->buffer != call->local)
        PyMem_Free(call->buffer);
}

/*
 * The full error vector of the call: `bound` (Model.bind), the array given, or
 * read from errors into `to` (n_errors doubles).
 */
static int prepare_errors(Model *m, PyObject *errors, const double *bound, Call *call,
                          double *to)
{
    if (bound != NULL) {
        call->edata = bound;
        return 0;
    }
    if (errors == Py_None)
        errors = m->zero;
    if (PyArray_CheckExact(errors)) {
        PyArrayObject *a = (PyArrayObject *)errors;
        if (plain_doubles(a) && PyArray_NDIM(a) == 1 && PyArray_DIM(a, 0) == m->n_errors) {
            Py_INCREF(a);
            call->e = a;
            call->edata = PyArray_DATA(a);
            return 0;
        }
    }
    int read = read_errors(m, errors, to);
    if (read < 0)
        return -1;
    if (read) {
        call->edata = to;
        return 0;
    }
    call->e = error_array(m, errors);
    if (call->e == NULL)
        return -1;
    call->edata = PyArray_DATA(call->e);
    return 0;
}

static int model_prepare(Model *m, PyObject *q, PyObject *errors, const double *bound,
                         Call *call)
{
    call->q = call->e = NULL;
    Py_ssize_t size = m->n_joints + m->n_errors;
    call->buffer = size <= LOCAL_DOUBLES ? call->local : PyMem_Malloc(size * sizeof(double));
    if (call->buffer == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    if (read_one(q, m->n_joints, call->buffer) && all_finite(call->buffer, m->n_joints)) {
        call->qdata = call->buffer;
        call->q_nd = 1;
        call->rows = 1;
    } else {
        call->q = joint_array(m, q);
        if (call->q == NULL) {
            call_done(call);
            return -1;
        }
        call->qdata = PyArray_DATA(call->q);
        call->q_nd = PyArray_NDIM(call->q);
        call->rows = call->q_nd == 2 ? PyArray_DIM(call->q, 0) : 1;
    }
    if (prepare_errors(m, errors, bound, call, call->buffer + m->n_joints) < 0) {
        call_done(call);
        return -1;
    }
    return 0;
}

/*
 * What a call writes for a block of `count` rows from `first`: out[k] points to the
 * count values of output k (n_outputs pointers).
 */
typedef void (*BlockWriter)(const double *const *out, Py_ssize_t count, Py_ssize_t first,
                            void *context);

/* Pointers to the outputs of a register file of `width` doubles per slot. */
static int output_pointers(const Program *p, const double *r, Py_ssize_t width,
                           const double ***out)
{
    *out = PyMem_Malloc((p->n_outputs ? p->n_outputs : 1) * sizeof(double *));
    if (*out == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (Py_ssize_t k = 0; k < p->n_outputs; k++)
        (*out)[k] = r + p->outputs[k] * width;
    return 0;
}

/* The late program on one configuration, in the model's own register file. */
static int model_one(Model *m, const double *q, BlockWriter write, void *context)
{
    const Program *p = m->late;
    const double *local[64], **out = local;
    if (p->n_outputs > 64 && output_pointers(p, m->regs, 1, &out) < 0)
        return -1;
    for (Py_ssize_t k = 0; out == local && k < p->n_outputs; k++)
        local[k] = m->regs + p->outputs[k];
    memcpy(m->regs + p->n_const + p->n_uniform, q, m->n_joints * sizeof(double));
    execute_one(p, m->regs);
    write(out, 1, 0, context);
    if (out != local)
        PyMem_Free(out);
    return 0;
}

/* Rows per block of a batch for a program of `slots` slots. */
static Py_ssize_t block_width(Py_ssize_t slots)
{
    Py_ssize_t width = BLOCK_DOUBLES / (slots ? slots : 1);
    return width < 1 ? 1 : width > MAX_WIDTH ? MAX_WIDTH : width;
}

/* Run the late program on the rows of q (M, N), block by block. */
static int model_rows(Model *m, const double *q, Py_ssize_t rows, BlockWriter write,
                      void *context)
{
    const Program *p = m->late;
    Py_ssize_t width = block_width(p->n_slots);
    if (rows < width)
        width = rows;
    if (width == 0)
        return 0;
    const double **out = NULL;
    double *r = registers(p, m->regs + p->n_const, width);
    if (r == NULL || output_pointers(p, r, width, &out) < 0) {
        PyMem_Free(r);
        return -1;
    }
    Py_ssize_t first = p->n_const + p->n_uniform, n = m->n_joints;
    for (Py_ssize_t start = 0; start < rows; start += width) {
        Py_ssize_t count = rows - start < width ? rows - start : width;
        for (Py_ssize_t j = 0; j < n; j++)
            for (Py_ssize_t i = 0; i < count; i++)
                r[(first + j) * width + i] = q[(start + i) * n + j];
        if (width == MAX_WIDTH)
            execute_full_block(p, r, m->regs);
        else
            execute_any_block(p, r, width, m->regs);
        write(out, count, start, context);
    }
    PyMem_Free(r);
    PyMem_Free(out);
    return 0;
}

/* Set the stage of the call's errors and run on its q, (N,) or (M, N). */
static int model_run(Model *m, Call *call, BlockWriter write, void *context)
{
    model_stage(m, call->edata);
    if (call->q_nd == 1)
        return model_one(m, call->qdata, write, context);
    return model_rows(m, call->qdata, call->rows, write, context);
}

/* Top rows (12 pointers to `count` values) -> 4x4s at `to`, bottom row 0 0 0 last. */
static void homogeneous(const double *const *top, Py_ssize_t count, double last,
                        double *to)
{
    for (Py_ssize_t i = 0; i < count; i++, to += 16) {
        for (int k = 0; k < 12; k++)
            to[k] = top[k][i];
        to[12] = 0.0; to[13] = 0.0; to[14] = 0.0; to[15] = last;
    }
}

/*
 * The data of large results (POOL_SMALLEST to POOL_LARGEST bytes) comes from a small
 * pool of blocks freed by earlier results (NumPy's allocation policy, NEP 49, set only
 * while this module makes its arrays): a loop of batches reuses memory already
 * mapped instead of having the kernel map and zero fresh pages for every result,
 * which was half the time of a batch of 2e4 configurations.  At most POOL_BYTES are
 * kept; the arrays are ordinary ones that own their data.
 */
#define POOL_SLOTS 4
#define POOL_BYTES ((size_t)32 << 20)
#define POOL_LARGEST ((size_t)16 << 20)
#define POOL_SMALLEST ((size_t)256 << 10)
#define POOL_HEADER 64          /* the block's size, keeping the data aligned */

static struct {
    char *block[POOL_SLOTS];
    size_t kept;
    PyThread_type_lock lock;
} pool;

static size_t block_size(const char *block)
{
    size_t size;
    memcpy(&size, block, sizeof size);
    return size;
}

static void *pool_malloc(void *context, size_t size)
{
    size_t want = size + POOL_HEADER;
    char *block = NULL;
    PyThread_acquire_lock(pool.lock, WAIT_LOCK);
    for (int k = 0; k < POOL_SLOTS; k++) {
        size_t have = pool.block[k] != NULL ? block_size(pool.block[k]) : 0;
        if (have >= want && have / 2 <= want) {
            block = pool.block[k];
            pool.block[k] = NULL;
            pool.kept -= have;
            break;
        }
    }
    PyThread_release_lock(pool.lock);
    if (block == NULL) {
        if (size > SIZE_MAX - POOL_HEADER || (block = malloc(want)) == NULL)
            return NULL;
        memcpy(block, &want, sizeof want);
    }
    return block + POOL_HEADER;
}

static void pool_free(void *context, void *data, size_t size)
{
    if (data == NULL)
        return;
    char *block = (char *)data - POOL_HEADER;
    size_t have = block_size(block);
    PyThread_acquire_lock(pool.lock, WAIT_LOCK);
    for (int k = 0; k < POOL_SLOTS && have <= POOL_LARGEST
            && pool.kept + have <= POOL_BYTES; k++) {
        if (pool.block[k] == NULL) {
            pool.block[k] = block;
            pool.kept += have;
            block = NULL;
            break;
        }
    }
    PyThread_release_lock(pool.lock);
    free(block);
}

static void *pool_calloc(void *context, size_t count, size_t each)
{
    if (each != 0 && count > SIZE_MAX / each)
        return NULL;
    void *data = pool_malloc(context, count * each);
    if (data != NULL)
        memset(data, 0, count * each);
    return data;
}

static void *pool_realloc(void *context, void *data, size_t size)
{
    if (data == NULL)
        return pool_malloc(context, size);
    size_t have = block_size((char *)data - POOL_HEADER) - POOL_HEADER;
    if (size <= have)
        return data;
    void *moved = pool_malloc(context, size);
    if (moved != NULL) {
        memcpy(moved, data, have);
        pool_free(context, data, have);
    }
    return moved;
}

static PyDataMem_Handler pool_handler = {
    "scrpe_ros_result_pool", 1, {NULL, pool_malloc, pool_calloc, pool_realloc, pool_free}};
static PyObject *pool_policy;   /* the capsule NumPy takes: "mem_handler" */

static PyObject *new_array(int nd, npy_intp *dims)
{
    size_t bytes = sizeof(double);
    for (int k = 0; k < nd; k++)
        bytes *= (size_t)dims[k];
    if (bytes < POOL_SMALLEST || bytes > POOL_LARGEST || pool_policy == NULL)
        return PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
    PyObject *before = PyDataMem_SetHandler(pool_policy);
    if (before == NULL)
        return NULL;
    PyObject *array = PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
    PyObject *ours = PyDataMem_SetHandler(before);
    Py_DECREF(before);
    if (ours == NULL) {
        Py_XDECREF(array);
        return NULL;
    }
    Py_DECREF(ours);
    return array;
}

typedef struct {
    double *T, *D;
} PoseOut;

static void write_pose(const double *const *out, Py_ssize_t count, Py_ssize_t first,
                       void *context)
{
    PoseOut *o = context;
    homogeneous(out, count, 1.0, o->T + 16 * first);
    homogeneous(out + 12, count, 0.0, o->D + 16 * first);
}

/* The leading shape of results: () for q (N,), (M,) for q (M, N). */
static int lead(const Call *call, npy_intp *dims)
{
    if (call->q_nd == 2) {
        dims[0] = call->rows;
        return 1;
    }
    return 0;
}

static PyObject *pose_and_delta_of(Model *m, PyObject *q, PyObject *errors,
                                   const double *bound)
{
    Call call;
    if (model_prepare(m, q, errors, bound, &call) < 0)
        return NULL;
    npy_intp dims[3];
    int nd = lead(&call, dims);
    dims[nd] = 4;
    dims[nd + 1] = 4;
    PyObject *T = new_array(nd + 2, dims), *D = new_array(nd + 2, dims);
    PyObject *result = NULL;
    if (T != NULL && D != NULL) {
        PoseOut o = {PyArray_DATA((PyArrayObject *)T), PyArray_DATA((PyArrayObject *)D)};
        if (model_run(m, &call, write_pose, &o) == 0)
            result = PyTuple_Pack(2, T, D);
    }
    call_done(&call);
    Py_XDECREF(T);
    Py_XDECREF(D);
    return result;
}

static PyObject *model_pose_and_delta(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2 || m->kind != KIND_POSE) {
        PyErr_SetString(PyExc_TypeError, "pose_and_delta(q, errors) of a pose model");
        return NULL;
    }
    return pose_and_delta_of(m, args[0], args[1], NULL);
}

typedef struct {
    double *T, *D, *C, *w, *position, *orientation;
} EvaluationOut;

static void write_evaluation(const double *const *out, Py_ssize_t count,
                             Py_ssize_t first, void *context)
{
    EvaluationOut *o = context;
    Finished f;
    finish(out, out + 12, count, &f);
    homogeneous(out, count, 1.0, o->T + 16 * first);
    homogeneous(out + 12, count, 0.0, o->D + 16 * first);
    for (Py_ssize_t i = 0; i < count; i++) {
        Py_ssize_t row = first + i;
        double *C = o->C + 16 * row;
        corrected_rows(&f, out, out + 12, i, C);
        C[12] = 0.0; C[13] = 0.0; C[14] = 0.0; C[15] = 1.0;
        for (int k = 0; k < 3; k++)
            o->w[3 * row + k] = f.w[k][i];
        o->position[row] = f.position[i];
        o->orientation[row] = f.orientation[i];
    }
}

static PyObject *evaluate_of(Model *m, PyObject *q, PyObject *errors, const double *bound)
{
    Call call;
    if (model_prepare(m, q, errors, bound, &call) < 0)
        return NULL;
    npy_intp dims[3];
    int nd = lead(&call, dims);
    PyObject *arrays[6] = {NULL};
    PyObject *result = NULL;
    dims[nd] = 4;
    dims[nd + 1] = 4;
    for (int k = 0; k < 3; k++)
        arrays[k] = new_array(nd + 2, dims);
    dims[nd] = 3;
    arrays[3] = new_array(nd + 1, dims);
    arrays[4] = new_array(nd, dims);
    arrays[5] = new_array(nd, dims);
    for (int k = 0; k < 6; k++)
        if (arrays[k] == NULL)
            goto done;
    EvaluationOut o;
    double **fields[6] = {&o.T, &o.D, &o.C, &o.w, &o.position, &o.orientation};
    for (int k = 0; k < 6; k++)
        *fields[k] = PyArray_DATA((PyArrayObject *)arrays[k]);
    if (model_run(m, &call, write_evaluation, &o) < 0)
        goto done;
    result = PyTuple_New(6);
    if (result == NULL)
        goto done;
    for (int k = 0; k < 6; k++) {
        /* The magnitudes of one configuration as NumPy scalars (0-d arrays else). */
        PyObject *item = k < 4 ? arrays[k] : PyArray_Return((PyArrayObject *)arrays[k]);
        arrays[k] = NULL;
        if (item == NULL) {
            Py_CLEAR(result);
            goto done;
        }
        PyTuple_SET_ITEM(result, k, item);
    }
done:
    call_done(&call);
    for (int k = 0; k < 6; k++)
        Py_XDECREF(arrays[k]);
    return result;
}

static PyObject *model_evaluate(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2 || m->kind != KIND_POSE) {
        PyErr_SetString(PyExc_TypeError, "evaluate(q, errors) of a pose model");
        return NULL;
    }
    return evaluate_of(m, args[0], args[1], NULL);
}

typedef struct {
    double *out;
    Py_ssize_t n;
} FlatOut;

static void write_flat(const double *const *out, Py_ssize_t count, Py_ssize_t first,
                       void *context)
{
    FlatOut *o = context;
    for (Py_ssize_t i = 0; i < count; i++) {
        double *to = o->out + o->n * (first + i);
        for (Py_ssize_t k = 0; k < o->n; k++)
            to[k] = out[k][i];
    }
}

static PyObject *outputs_of(Model *m, PyObject *q, PyObject *errors, const double *bound)
{
    Call call;
    if (model_prepare(m, q, errors, bound, &call) < 0)
        return NULL;
    npy_intp dims[2] = {call.rows, m->late->n_outputs};
    PyObject *out = new_array(2, dims);
    if (out != NULL) {
        FlatOut o = {PyArray_DATA((PyArrayObject *)out), m->late->n_outputs};
        if (model_run(m, &call, write_flat, &o) < 0)
            Py_CLEAR(out);
    }
    call_done(&call);
    return out;
}

static PyObject *model_outputs(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "outputs(q, errors)");
        return NULL;
    }
    return outputs_of(m, args[0], args[1], NULL);
}

/* ----------------------------------------------------------------- Recorder */

typedef struct {
    PyObject_HEAD
    Model *model;
    PyTypeObject *record;   /* PoseRecord: a tuple of 22 floats */
    double *regs;           /* own register file: constants and this stage */
    vectorcallfunc vectorcall;
} Recorder;

static void recorder_dealloc(Recorder *self)
{
    Py_XDECREF(self->model);
    Py_XDECREF(self->record);
    PyMem_Free(self->regs);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/*
 * Read the N joint values of one state into `to`: a list or tuple of floats, or a
 * float64 or float32 array of N of any stride, finite; anything else goes through
 * Python (called with True: compiled.recorder_joints, the recorders' rule and its
 * messages on both paths).
 */
static int read_joints(Model *m, PyObject *q, Py_ssize_t n, double *to)
{
    if (read_one(q, n, to) && all_finite(to, n))
        return 0;
    PyObject *checked = PyObject_CallFunctionObjArgs(m->joints, q, Py_True, NULL);
    if (checked == NULL)
        return -1;
    int good = exact_floats(checked, n, to) && all_finite(to, n);
    Py_DECREF(checked);
    if (!good) {
        PyErr_Format(PyExc_ValueError, "record(q) takes %zd finite joint values", n);
        return -1;
    }
    return 0;
}

static PyObject *recorder_call(Recorder *self, PyObject *const *args, size_t nargsf,
                               PyObject *kwnames)
{
    if (PyVectorcall_NARGS(nargsf) != 1 || kwnames != NULL) {
        PyErr_SetString(PyExc_TypeError, "record(q) takes one argument");
        return NULL;
    }
    const Program *p = self->model->late;
    double *r = self->regs, local[64];
    /* Read first (it may run Python code, another thread), then run untouched. */
    double *q = p->n_inputs <= 64 ? local : PyMem_Malloc(p->n_inputs * sizeof(double));
    if (q == NULL)
        return PyErr_NoMemory();
    int bad = read_joints(self->model, args[0], p->n_inputs, q);
    if (!bad)
        memcpy(r + p->n_const + p->n_uniform, q, p->n_inputs * sizeof(double));
    if (q != local)
        PyMem_Free(q);
    if (bad)
        return NULL;
    execute_one(p, r);
    double T[12], D[12], C[12], values[22];
    const double *out[24];
    for (int k = 0; k < 24; k++)
        out[k] = r + p->outputs[k];
    for (int k = 0; k < 12; k++) {
        T[k] = *out[k];
        D[k] = *out[12 + k];
    }
    Finished f;
    finish(out, out + 12, 1, &f);
    corrected_rows(&f, out, out + 12, 0, C);
    values[0] = C[3]; values[1] = C[7]; values[2] = C[11];
    quaternion(C, values + 3);
    values[7] = T[3]; values[8] = T[7]; values[9] = T[11];
    quaternion(T, values + 10);
    values[14] = D[3]; values[15] = D[7]; values[16] = D[11];
    for (int k = 0; k < 3; k++)
        values[17 + k] = f.w[k][0];
    values[20] = f.position[0];
    values[21] = f.orientation[0];
    PyObject *record = self->record->tp_alloc(self->record, 22);
    if (record == NULL)
        return NULL;
    for (int k = 0; k < 22; k++) {
        PyObject *v = PyFloat_FromDouble(values[k]);
        if (v == NULL) {
            Py_DECREF(record);
            return NULL;
        }
        PyTuple_SET_ITEM(record, k, v);
    }
    return record;
}

static PyTypeObject RecorderType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "scrpe_ros.evaluation._native.Recorder",
    .tp_basicsize = sizeof(Recorder),
    .tp_dealloc = (destructor)recorder_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_call = PyVectorcall_Call,
    .tp_vectorcall_offset = offsetof(Recorder, vectorcall),
    .tp_doc = "record(q): the pose record of one configuration (Model.recorder).",
};

static PyObject *model_recorder(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2 || m->kind != KIND_POSE || !PyType_Check(args[1])
            || !PyType_IsSubtype((PyTypeObject *)args[1], &PyTuple_Type)) {
        PyErr_SetString(PyExc_TypeError,
                        "recorder(errors, record_type) of a pose model, a tuple type");
        return NULL;
    }
    PyArrayObject *e = error_array(m, args[0]);
    if (e == NULL)
        return NULL;
    model_stage(m, (const double *)PyArray_DATA(e));
    Py_DECREF(e);
    Recorder *r = PyObject_New(Recorder, &RecorderType);
    if (r == NULL)
        return NULL;
    r->vectorcall = (vectorcallfunc)recorder_call;
    r->regs = PyMem_Malloc(m->late->n_slots * sizeof(double));
    if (r->regs == NULL) {
        r->model = NULL;
        r->record = NULL;
        Py_DECREF(r);
        return PyErr_NoMemory();
    }
    memcpy(r->regs, m->regs, m->late->n_slots * sizeof(double));
    Py_INCREF(m);
    r->model = m;
    Py_INCREF(args[1]);
    r->record = (PyTypeObject *)args[1];
    return (PyObject *)r;
}

/* -------------------------------------------------------------------- Bound */

/* A model with its errors read once (Model.bind): calls take q alone. */
typedef struct {
    PyObject_HEAD
    Model *model;
    double *errors;         /* own copy of the full error vector */
} Bound;

static void bound_dealloc(Bound *self)
{
    Py_XDECREF(self->model);
    PyMem_Free(self->errors);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *bound_pose_and_delta(Bound *self, PyObject *q)
{
    return pose_and_delta_of(self->model, q, NULL, self->errors);
}

static PyObject *bound_evaluate(Bound *self, PyObject *q)
{
    return evaluate_of(self->model, q, NULL, self->errors);
}

static PyObject *bound_outputs(Bound *self, PyObject *q)
{
    return outputs_of(self->model, q, NULL, self->errors);
}

static PyObject *bound_get_errors(Bound *self, void *closure)
{
    npy_intp n = self->model->n_errors;
    PyObject *out = new_array(1, &n);
    if (out != NULL)
        memcpy(PyArray_DATA((PyArrayObject *)out), self->errors, n * sizeof(double));
    return out;
}

static PyMethodDef bound_methods[] = {
    {"pose_and_delta", (PyCFunction)bound_pose_and_delta, METH_O,
     "pose_and_delta(q) -> (T, dT) at the bound errors."},
    {"evaluate", (PyCFunction)bound_evaluate, METH_O,
     "evaluate(q) -> Model.evaluate's tuple at the bound errors."},
    {"outputs", (PyCFunction)bound_outputs, METH_O,
     "outputs(q) -> Model.outputs at the bound errors."},
    {NULL}
};

static PyGetSetDef bound_getset[] = {
    {"errors", (getter)bound_get_errors, NULL, "A copy of the bound error vector.", NULL},
    {NULL}
};

static PyTypeObject BoundType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "scrpe_ros.evaluation._native.Bound",
    .tp_basicsize = sizeof(Bound),
    .tp_dealloc = (destructor)bound_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "A model bound to one error vector (Model.bind): calls take q alone.",
    .tp_methods = bound_methods,
    .tp_getset = bound_getset,
};

static PyObject *model_bind(Model *m, PyObject *errors)
{
    double *copy = PyMem_Malloc((m->n_errors + 1) * sizeof(double));
    if (copy == NULL)
        return PyErr_NoMemory();
    Call call;
    call.e = NULL;
    if (prepare_errors(m, errors, NULL, &call, copy) < 0) {
        Py_XDECREF(call.e);
        PyMem_Free(copy);
        return NULL;
    }
    if (call.edata != copy)
        memcpy(copy, call.edata, m->n_errors * sizeof(double));
    Py_XDECREF(call.e);
    Bound *b = PyObject_New(Bound, &BoundType);
    if (b == NULL) {
        PyMem_Free(copy);
        return NULL;
    }
    Py_INCREF(m);
    b->model = m;
    b->errors = copy;
    return (PyObject *)b;
}

static PyObject *model_get_width(Model *self, void *closure)
{
    return PyLong_FromSsize_t(block_width(self->late->n_slots));
}

static PyGetSetDef model_getset[] = {
    {"width", (getter)model_get_width, NULL, "Rows per block of a batch.", NULL},
    {NULL}
};

static PyMethodDef model_methods[] = {
    {"pose_and_delta", (PyCFunction)(void (*)(void))model_pose_and_delta, METH_FASTCALL,
     "pose_and_delta(q, errors) -> (T, dT), each (..., 4, 4)."},
    {"evaluate", (PyCFunction)(void (*)(void))model_evaluate, METH_FASTCALL,
     "evaluate(q, errors) -> (nominal, dT, corrected, rotation vector, position error, "
     "orientation error)."},
    {"outputs", (PyCFunction)(void (*)(void))model_outputs, METH_FASTCALL,
     "outputs(q, errors) -> (M, outputs) array of the late program's outputs."},
    {"recorder", (PyCFunction)(void (*)(void))model_recorder, METH_FASTCALL,
     "recorder(errors, record_type) -> record(q), fixed at these errors."},
    {"bind", (PyCFunction)model_bind, METH_O,
     "bind(errors) -> Bound: the errors read once, calls that take q alone."},
    {NULL}
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "scrpe_ros.evaluation._native.Model",
    .tp_basicsize = sizeof(Model),
    .tp_dealloc = (destructor)model_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Model(early, late, pose, joints, errors, link_shape=(0, 0)): a two-stage "
              "compiled model.",
    .tp_new = model_new,
    .tp_methods = model_methods,
    .tp_getset = model_getset,
};

/* ------------------------------------------------------------------- module */

static PyObject *native_run(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3 || !PyObject_TypeCheck(args[0], &ProgramType)) {
        PyErr_SetString(PyExc_TypeError, "run(program, uniforms, inputs)");
        return NULL;
    }
    Program *p = (Program *)args[0];
    PyArrayObject *u = (PyArrayObject *)PyArray_FROM_OTF(args[1], NPY_DOUBLE,
                                                         NPY_ARRAY_IN_ARRAY);
    PyArrayObject *x = (PyArrayObject *)PyArray_FROM_OTF(args[2], NPY_DOUBLE,
                                                         NPY_ARRAY_IN_ARRAY);
    PyObject *result = NULL;
    double *r = NULL;
    if (u == NULL || x == NULL)
        goto done;
    if (PyArray_SIZE(u) != p->n_uniform || PyArray_SIZE(x) != p->n_inputs) {
        PyErr_SetString(PyExc_ValueError, "run: wrong count of uniforms or inputs");
        goto done;
    }
    r = registers(p, PyArray_DATA(u), 1);
    if (r == NULL)
        goto done;
    memcpy(r + p->n_const + p->n_uniform, PyArray_DATA(x), p->n_inputs * sizeof(double));
    execute_one(p, r);
    result = PyTuple_New(p->n_outputs);
    for (Py_ssize_t k = 0; result != NULL && k < p->n_outputs; k++) {
        PyObject *v = PyFloat_FromDouble(r[p->outputs[k]]);
        if (v == NULL)
            Py_CLEAR(result);
        else
            PyTuple_SET_ITEM(result, k, v);
    }
done:
    PyMem_Free(r);
    Py_XDECREF(u);
    Py_XDECREF(x);
    return result;
}

static PyObject *native_sincos(PyObject *module, PyObject *values)
{
    PyArrayObject *x = (PyArrayObject *)PyArray_FROM_OTF(values, NPY_DOUBLE,
                                                         NPY_ARRAY_IN_ARRAY);
    if (x == NULL)
        return NULL;
    npy_intp n = PyArray_SIZE(x);
    PyObject *s = PyArray_SimpleNew(1, &n, NPY_DOUBLE), *c = PyArray_SimpleNew(1, &n,
                                                                               NPY_DOUBLE);
    PyObject *result = NULL;
    if (s != NULL && c != NULL) {
        sincos_values(PyArray_DATA(x), PyArray_DATA((PyArrayObject *)s),
                      PyArray_DATA((PyArrayObject *)c), n);
        result = PyTuple_Pack(2, s, c);
    }
    Py_DECREF(x);
    Py_XDECREF(s);
    Py_XDECREF(c);
    return result;
}

static PyMethodDef native_methods[] = {
    {"sincos", (PyCFunction)native_sincos, METH_O,
     "sincos(values) -> (sin, cos) of the values (flattened) as a batch computes them."},
    {"run", (PyCFunction)(void (*)(void))native_run, METH_FASTCALL,
     "run(program, uniforms, inputs) -> tuple of the outputs (one configuration)."},
    {NULL}
};

static struct PyModuleDef native_module = {
    PyModuleDef_HEAD_INIT, "scrpe_ros.evaluation._native",
    "Register machine for the compiled model's flat programs (scrpe_ros.evaluation.native).",
    -1, native_methods,
};

PyMODINIT_FUNC PyInit__native(void)
{
    import_array();
    if (PyType_Ready(&ProgramType) < 0 || PyType_Ready(&ModelType) < 0
            || PyType_Ready(&RecorderType) < 0 || PyType_Ready(&BoundType) < 0)
        return NULL;
    pool.lock = PyThread_allocate_lock();
    if (pool.lock == NULL)
        return PyErr_NoMemory();
    pool_policy = PyCapsule_New(&pool_handler, "mem_handler", NULL);
    if (pool_policy == NULL)
        return NULL;
    PyObject *m = PyModule_Create(&native_module);
    if (m == NULL)
        return NULL;
    if (PyModule_AddObjectRef(m, "Program", (PyObject *)&ProgramType) < 0
            || PyModule_AddObjectRef(m, "Model", (PyObject *)&ModelType) < 0
            || PyModule_AddIntConstant(m, "OP_COUNT", OP_COUNT) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    PyObject *ops = PyDict_New();
    for (int k = 0; ops != NULL && k < OP_COUNT; k++) {
        PyObject *v = PyLong_FromLong(k);
        if (v == NULL || PyDict_SetItemString(ops, OP_NAMES[k], v) < 0)
            Py_CLEAR(ops);
        Py_XDECREF(v);
    }
    if (ops == NULL || PyModule_AddObject(m, "OPCODES", ops) < 0) {
        Py_XDECREF(ops);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
