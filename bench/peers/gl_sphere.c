/* gl_sphere.c -- the lecture's "sphere made of polygons": Mesa's fixed-function
 * OpenGL through OSMesa (off-screen, software), a gluSphere with Gouraud
 * shading and GL's Blinn-Phong lighting, read back with glReadPixels.
 *
 *   gl_sphere SCENE.gl SLICES OUT.png
 *
 * SCENE.gl is the flat description gl.py writes from a scene JSON (one
 * "key values..." per line). The sphere has SLICES slices and SLICES / 2
 * stacks. The framebuffer is RGBA float when OSMesa offers it (else 8 bit);
 * the read-back values get the contract's sRGB transfer and half-up
 * quantisation here in double, so the comparison measures GL's lighting and
 * tessellation, not its output path. Not part of the product.
 */
#include <GL/gl.h>
#include <GL/glu.h>
#include <GL/osmesa.h>
#include <math.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct gl_light {
    float pos[4], amb[4], dif[4], spe[4], dir[3], att[3], cutoff, expo;
};

struct gl_scene {
    int w, h, bits, srgb, alpha, ortho, local_viewer;
    double fov, vh, eye[3], look[3], up[3], c[3], r, near_, far_;
    float bg[4], ma[4], md[4], ms[4], me[4], shin, gamb[4];
    int nl;
    struct gl_light l[8];
};

static int rd(FILE *f, struct gl_scene *s)
{
    char key[64];
    memset(s, 0, sizeof *s);
    while (fscanf(f, "%63s", key) == 1) {
#define F3(a) (fscanf(f, "%f %f %f", &(a)[0], &(a)[1], &(a)[2]) == 3)
#define D3(a) (fscanf(f, "%lf %lf %lf", &(a)[0], &(a)[1], &(a)[2]) == 3)
        int ok = 1;
        if (!strcmp(key, "size")) ok = fscanf(f, "%d %d", &s->w, &s->h) == 2;
        else if (!strcmp(key, "bits")) ok = fscanf(f, "%d", &s->bits) == 1;
        else if (!strcmp(key, "srgb")) ok = fscanf(f, "%d", &s->srgb) == 1;
        else if (!strcmp(key, "alpha")) ok = fscanf(f, "%d", &s->alpha) == 1;
        else if (!strcmp(key, "ortho")) ok = fscanf(f, "%d %lf %lf", &s->ortho, &s->fov, &s->vh) == 3;
        else if (!strcmp(key, "local_viewer")) ok = fscanf(f, "%d", &s->local_viewer) == 1;
        else if (!strcmp(key, "eye")) ok = D3(s->eye);
        else if (!strcmp(key, "look")) ok = D3(s->look);
        else if (!strcmp(key, "up")) ok = D3(s->up);
        else if (!strcmp(key, "sphere")) ok = D3(s->c) && fscanf(f, "%lf", &s->r) == 1;
        else if (!strcmp(key, "clip")) ok = fscanf(f, "%lf %lf", &s->near_, &s->far_) == 2;
        else if (!strcmp(key, "bg")) ok = F3(s->bg);
        else if (!strcmp(key, "ambient")) ok = F3(s->ma);
        else if (!strcmp(key, "diffuse")) ok = F3(s->md);
        else if (!strcmp(key, "specular")) ok = F3(s->ms);
        else if (!strcmp(key, "emission")) ok = F3(s->me);
        else if (!strcmp(key, "shininess")) ok = fscanf(f, "%f", &s->shin) == 1;
        else if (!strcmp(key, "global_ambient")) ok = F3(s->gamb);
        else if (!strcmp(key, "light")) {
            if (s->nl >= 8) return -1;
            struct gl_light *l = &s->l[s->nl++];
            ok = fscanf(f, "%f %f %f %f", &l->pos[0], &l->pos[1], &l->pos[2], &l->pos[3]) == 4 &&
                 F3(l->amb) && F3(l->dif) && F3(l->spe) && F3(l->dir) && F3(l->att) &&
                 fscanf(f, "%f %f", &l->cutoff, &l->expo) == 2;
            l->amb[3] = l->dif[3] = l->spe[3] = 1.0f;
        } else return -1;
        if (!ok) return -1;
    }
    s->ma[3] = s->md[3] = s->ms[3] = s->me[3] = s->gamb[3] = 1.0f;
    return s->w > 0 && s->h > 0 ? 0 : -1;
}

static double srgb(double v)
{
    return v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
}

static int write_png(const char *path, const struct gl_scene *s, const float *px)
{
    FILE *f = fopen(path, "wb");
    if (!f) return -1;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    if (setjmp(png_jmpbuf(png))) {
        fclose(f);
        return -1;
    }
    png_init_io(png, f);
    int ch = s->alpha ? 4 : 3, bytes = s->bits / 8;
    png_set_IHDR(png, info, (png_uint_32)s->w, (png_uint_32)s->h, s->bits,
                 s->alpha ? PNG_COLOR_TYPE_RGBA : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    unsigned char *row = malloc((size_t)s->w * (size_t)ch * (size_t)bytes);
    double maxv = s->bits == 16 ? 65535.0 : 255.0;
    for (int y = 0; y < s->h; y++) {
        const float *src = px + (size_t)(s->h - 1 - y) * (size_t)s->w * 4; /* GL is bottom-up */
        for (int x = 0; x < s->w; x++) {
            for (int c = 0; c < ch; c++) {
                double v = src[x * 4 + c];
                v = v < 0 ? 0 : (v > 1 ? 1 : v);
                if (c < 3 && s->srgb) v = srgb(v);
                unsigned q = (unsigned)floor(v * maxv + 0.5);
                size_t o = ((size_t)x * (size_t)ch + (size_t)c) * (size_t)bytes;
                if (bytes == 2) {
                    row[o] = (unsigned char)(q >> 8);
                    row[o + 1] = (unsigned char)(q & 255);
                } else row[o] = (unsigned char)q;
            }
        }
        png_write_row(png, row);
    }
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    free(row);
    return fclose(f);
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: gl_sphere SCENE.gl SLICES OUT.png\n");
        return 2;
    }
    FILE *f = fopen(argv[1], "r");
    struct gl_scene s;
    if (!f || rd(f, &s) != 0) {
        fprintf(stderr, "gl_sphere: cannot read %s\n", argv[1]);
        return 2;
    }
    fclose(f);
    int slices = atoi(argv[2]);
    OSMesaContext ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, NULL);
    size_t n = (size_t)s.w * (size_t)s.h * 4;
    float *fb = malloc(n * sizeof(float));
    if (!ctx || !fb) return 1;
    if (!OSMesaMakeCurrent(ctx, fb, GL_FLOAT, s.w, s.h)) {
        /* no float framebuffer: an 8-bit one, read back as float all the same */
        static unsigned char *b8;
        b8 = malloc(n);
        if (!b8 || !OSMesaMakeCurrent(ctx, b8, GL_UNSIGNED_BYTE, s.w, s.h)) return 1;
    }
    glViewport(0, 0, s.w, s.h);
    glClearColor(s.bg[0], s.bg[1], s.bg[2], s.alpha ? 0.0f : 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    double a = (double)s.w / s.h;
    if (s.ortho) glOrtho(-a * s.vh / 2, a * s.vh / 2, -s.vh / 2, s.vh / 2, s.near_, s.far_);
    else gluPerspective(s.fov, a, s.near_, s.far_);
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();
    gluLookAt(s.eye[0], s.eye[1], s.eye[2], s.look[0], s.look[1], s.look[2], s.up[0], s.up[1],
              s.up[2]);
    glEnable(GL_DEPTH_TEST);
    glEnable(GL_LIGHTING);
    glEnable(GL_NORMALIZE);
    glShadeModel(GL_SMOOTH);
    glLightModelfv(GL_LIGHT_MODEL_AMBIENT, s.gamb);
    glLightModeli(GL_LIGHT_MODEL_LOCAL_VIEWER, s.local_viewer);
    for (int i = 0; i < s.nl; i++) {
        GLenum L = GL_LIGHT0 + (GLenum)i;
        const struct gl_light *l = &s.l[i];
        glEnable(L);
        glLightfv(L, GL_POSITION, l->pos); /* transformed by the current (view) matrix */
        glLightfv(L, GL_AMBIENT, l->amb);
        glLightfv(L, GL_DIFFUSE, l->dif);
        glLightfv(L, GL_SPECULAR, l->spe);
        glLightfv(L, GL_SPOT_DIRECTION, l->dir);
        glLightf(L, GL_SPOT_CUTOFF, l->cutoff);
        glLightf(L, GL_SPOT_EXPONENT, l->expo);
        glLightf(L, GL_CONSTANT_ATTENUATION, l->att[0]);
        glLightf(L, GL_LINEAR_ATTENUATION, l->att[1]);
        glLightf(L, GL_QUADRATIC_ATTENUATION, l->att[2]);
    }
    glMaterialfv(GL_FRONT, GL_AMBIENT, s.ma);
    glMaterialfv(GL_FRONT, GL_DIFFUSE, s.md);
    glMaterialfv(GL_FRONT, GL_SPECULAR, s.ms);
    glMaterialfv(GL_FRONT, GL_EMISSION, s.me);
    glMaterialf(GL_FRONT, GL_SHININESS, s.shin);
    glTranslated(s.c[0], s.c[1], s.c[2]);
    GLUquadric *q = gluNewQuadric();
    gluQuadricNormals(q, GLU_SMOOTH);
    gluSphere(q, s.r, slices, slices / 2 > 2 ? slices / 2 : 2);
    gluDeleteQuadric(q);
    glFinish();
    float *px = malloc(n * sizeof(float));
    if (!px) return 1;
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, s.w, s.h, GL_RGBA, GL_FLOAT, px);
    int rc = write_png(argv[3], &s, px);
    OSMesaDestroyContext(ctx);
    free(px);
    free(fb);
    return rc == 0 ? 0 : 1;
}
