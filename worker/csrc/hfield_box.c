/* A lossless pre-filter for MuJoCo's box-versus-height-field collision.
 *
 * MuJoCo tests a box against every terrain prism under its bounding box with a general
 * convex solver (GJK, then EPA), whether or not the two touch. On robofarm's rough terrain
 * most of those prisms are near the box but apart from it, and those tests are most of a
 * simulation step. This filter runs a few separating-axis tests first (the triangle's plane,
 * the box's three face normals and the prism's three side faces). Only when some prism is
 * not separated from the box by more than SEPARATION does it call MuJoCo's own function,
 * which then computes every contact exactly as it always does; otherwise there is nothing to
 * find and it returns no contact. The contacts, and so every trajectory, are bit for bit the
 * ones of stock MuJoCo (tests/worker/test_collision.py checks that).
 *
 * It walks the prisms in MuJoCo's order and triangulation (mjc_ConvexHField) and is
 * compiled at run time against the installed MuJoCo's own headers (worker/collision.py).
 */
#include <math.h>

#include <mujoco/mujoco.h>

/* Separations below this are left to MuJoCo's solver, far above its tolerance. */
#define SEPARATION 1e-5

static mjfCollision stock = 0;

/* Half-width of the box's projection on the unit axis n; R's columns are the box's axes. */
static inline mjtNum reach(const mjtNum n[3], const mjtNum R[9], const mjtNum h[3]) {
  mjtNum r = 0;
  for (int j = 0; j < 3; j++) {
    r += fabs(n[0]*R[j] + n[1]*R[3+j] + n[2]*R[6+j]) * h[j];
  }
  return r;
}

/* 1 if one of the tested axes separates the box (centre p, axes R, half-sizes h) from the
 * prism between the triangle t and the floor at z = -base. */
static int separated(const mjtNum t[3][3], mjtNum base, const mjtNum p[3],
                     const mjtNum R[9], const mjtNum h[3]) {
  mjtNum a[3] = {t[1][0]-t[0][0], t[1][1]-t[0][1], t[1][2]-t[0][2]};
  mjtNum b[3] = {t[2][0]-t[0][0], t[2][1]-t[0][1], t[2][2]-t[0][2]};
  mjtNum n[3] = {a[1]*b[2]-a[2]*b[1], a[2]*b[0]-a[0]*b[2], a[0]*b[1]-a[1]*b[0]};
  if (n[2] < 0) {
    n[0] = -n[0]; n[1] = -n[1]; n[2] = -n[2];
  }
  mjtNum len = sqrt(n[0]*n[0] + n[1]*n[1] + n[2]*n[2]);
  n[0] /= len; n[1] /= len; n[2] /= len;

  /* the top face: the whole prism lies below the triangle's plane */
  mjtNum gap = (p[0]-t[0][0])*n[0] + (p[1]-t[0][1])*n[1] + (p[2]-t[0][2])*n[2] - reach(n, R, h);
  if (gap > SEPARATION) return 1;

  /* the box's faces: the prism's six corners against the box's slab on each axis */
  for (int j = 0; j < 3; j++) {
    mjtNum u[3] = {R[j], R[3+j], R[6+j]};
    mjtNum c = p[0]*u[0] + p[1]*u[1] + p[2]*u[2];
    mjtNum lo = INFINITY, hi = -INFINITY;
    for (int k = 0; k < 3; k++) {
      mjtNum xy = t[k][0]*u[0] + t[k][1]*u[1];
      mjtNum top = xy + t[k][2]*u[2], bottom = xy - base*u[2];
      lo = fmin(lo, fmin(top, bottom));
      hi = fmax(hi, fmax(top, bottom));
    }
    if (lo - (c + h[j]) > SEPARATION || (c - h[j]) - hi > SEPARATION) return 1;
  }

  /* the prism's three vertical sides, each with its outward horizontal normal */
  for (int k = 0; k < 3; k++) {
    const mjtNum* e0 = t[k];
    const mjtNum* e1 = t[(k+1) % 3];
    const mjtNum* other = t[(k+2) % 3];
    mjtNum s[3] = {e1[1]-e0[1], e0[0]-e1[0], 0};
    mjtNum sl = sqrt(s[0]*s[0] + s[1]*s[1]);
    s[0] /= sl; s[1] /= sl;
    if ((other[0]-e0[0])*s[0] + (other[1]-e0[1])*s[1] > 0) {
      s[0] = -s[0]; s[1] = -s[1];
    }
    if ((p[0]-e0[0])*s[0] + (p[1]-e0[1])*s[1] - reach(s, R, h) > SEPARATION) return 1;
  }
  return 0;
}

static int hfield_box(const mjModel* m, mjData* d, mjPreContact* con, int g1, int g2,
                      mjtNum margin) {
  /* a margin widens MuJoCo's test in ways these axes do not model: leave it to MuJoCo */
  if (margin != 0) return stock(m, d, con, g1, g2, margin);

  int hid = m->geom_dataid[g1];
  const mjtNum* size = m->hfield_size + 4*hid;
  int nrow = m->hfield_nrow[hid], ncol = m->hfield_ncol[hid];
  const float* height = m->hfield_data + m->hfield_adr[hid];
  const mjtNum* pos1 = d->geom_xpos + 3*g1;
  const mjtNum* mat1 = d->geom_xmat + 9*g1;
  const mjtNum* pos2 = d->geom_xpos + 3*g2;
  const mjtNum* mat2 = d->geom_xmat + 9*g2;
  const mjtNum* h = m->geom_size + 3*g2;

  /* the box in the height field's frame */
  mjtNum v[3] = {pos2[0]-pos1[0], pos2[1]-pos1[1], pos2[2]-pos1[2]}, p[3], R[9];
  for (int i = 0; i < 3; i++) {
    p[i] = mat1[i]*v[0] + mat1[3+i]*v[1] + mat1[6+i]*v[2];
    for (int j = 0; j < 3; j++) {
      R[3*i+j] = mat1[i]*mat2[j] + mat1[3+i]*mat2[3+j] + mat1[6+i]*mat2[6+j];
    }
  }
  mjtNum ext[3];
  for (int i = 0; i < 3; i++) {
    ext[i] = fabs(R[3*i])*h[0] + fabs(R[3*i+1])*h[1] + fabs(R[3*i+2])*h[2];
  }
  mjtNum xmin = p[0]-ext[0], xmax = p[0]+ext[0];
  mjtNum ymin = p[1]-ext[1], ymax = p[1]+ext[1];
  mjtNum zmin = p[2]-ext[2], zmax = p[2]+ext[2];
  if (xmin > size[0] || xmax < -size[0] || ymin > size[1] || ymax < -size[1] ||
      zmin > size[2] || zmax < -size[3]) {
    return 0;
  }

  /* the sub-grid under the box's bounding box, as MuJoCo computes it */
  int cmin = (int) floor((xmin + size[0]) / (2*size[0]) * (ncol-1));
  int cmax = (int) ceil((xmax + size[0]) / (2*size[0]) * (ncol-1));
  int rmin = (int) floor((ymin + size[1]) / (2*size[1]) * (nrow-1));
  int rmax = (int) ceil((ymax + size[1]) / (2*size[1]) * (nrow-1));
  cmin = cmin < 0 ? 0 : cmin;
  cmax = cmax > ncol-1 ? ncol-1 : cmax;
  rmin = rmin < 0 ? 0 : rmin;
  rmax = rmax > nrow-1 ? nrow-1 : rmax;
  mjtNum dx = 2*size[0] / (ncol-1), dy = 2*size[1] / (nrow-1);
  const int dr[2] = {1, 0};

  /* each row of cells is a strip of triangles: every new vertex closes one with the last two */
  for (int r = rmin; r < rmax; r++) {
    mjtNum t[3][3] = {{0}};
    int count = 0;
    for (int c = cmin; c <= cmax; c++) {
      for (int i = 0; i < 2; i++) {
        for (int k = 0; k < 2; k++) {
          t[k][0] = t[k+1][0]; t[k][1] = t[k+1][1]; t[k][2] = t[k+1][2];
        }
        t[2][0] = dx*c - size[0];
        t[2][1] = dy*(r + dr[i]) - size[1];
        t[2][2] = height[(r + dr[i])*ncol + c] * size[2];
        if (++count < 3) continue;
        if (t[0][2] < zmin && t[1][2] < zmin && t[2][2] < zmin) continue;  /* MuJoCo's skip */
        if (!separated(t, size[3], p, R, h)) {
          return stock(m, d, con, g1, g2, margin);
        }
      }
    }
  }
  return 0;
}

/* Put the filter in MuJoCo's collision table (process-wide); idempotent. */
int robofarm_install(void) {
  if (!stock) stock = mjCOLLISIONFUNC[mjGEOM_HFIELD][mjGEOM_BOX];
  mjCOLLISIONFUNC[mjGEOM_HFIELD][mjGEOM_BOX] = hfield_box;
  return 1;
}

/* Give MuJoCo back its own function. */
int robofarm_uninstall(void) {
  if (stock) mjCOLLISIONFUNC[mjGEOM_HFIELD][mjGEOM_BOX] = stock;
  return stock != 0;
}

/* 1 while the filter is the table's entry. */
int robofarm_installed(void) {
  return stock != 0 && mjCOLLISIONFUNC[mjGEOM_HFIELD][mjGEOM_BOX] == hfield_box;
}
