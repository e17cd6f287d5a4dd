#pragma once
// Software renderer for figures: z-buffered triangles, Lambert shading with one fixed light plus
// ambient, an orthographic or perspective camera that frames the mesh, and an optional per-vertex
// scalar field drawn as a heat map with a colour bar (min/max labels and units).
//
//   RenderOptions o; o.width = 512; o.height = 512; o.view = View::ThreeQuarter;
//   Image img = render_mesh(V, F, o);                  // grey shaded
//   Image err = render_mesh(V, F, per_vertex_mm, o);   // heat map + colour bar, o.units = "mm"
//   write_png("err.png", err);
//
// Conventions: the camera looks along -z of the view frame (y up, x right). The view rotation is
// applied about the mesh's bounding-box centre; the projected bounding box is then scaled to fill
// the viewport minus `margin` on every side and centred. Triangles are not culled (open meshes show
// their back side); each pixel's normal is turned towards the viewer, so both sides are lit alike.
// Output depends only on the inputs: pixel centres are tested in a fixed triangle order and depth
// ties keep the first triangle, so the rows split over threads give the serial result.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "mesh/render/colormap.hpp"
#include "mesh/render/render_image.hpp"
#include "mesh/types.hpp"

namespace mg::mesh {

enum class View { Front, ThreeQuarter, Side };

// "front", "three-quarter" or "side"; anything else throws mg::UsageError.
View parse_view(const std::string& name);

// Rotation (world -> view frame) of a named view for a face looking along +z with y up:
// front = identity, three-quarter = 35 degrees about y (the face turns to its left), side = 90 degrees.
Eigen::Matrix3d view_rotation(View view);

struct RenderOptions {
  int width = 512, height = 512;  // output size in pixels (colour bar included)
  View view = View::Front;
  bool use_rotation = false;  // true: `rotation` replaces the named view
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  bool perspective = false;
  double fov_deg = 25;                      // perspective only: full vertical field of view of the bounding sphere
  double margin = 0.05;                     // fraction of the viewport left free on each side
  int supersample = 2;                      // s x s samples per pixel, box-filtered (1 = none)
  Eigen::Vector3d light{-0.35, 0.45, 1.0};  // direction towards the light, view frame (normalised inside)
  double ambient = 0.15;                    // intensity = ambient + (1 - ambient) * max(0, n . l)
  double field_ambient = 0.45;              // the same for heat maps: more ambient keeps dark sides readable
  Rgb background{255, 255, 255};
  Rgb surface{205, 205, 205};  // mesh colour without a field
  // Field drawing (render_mesh with a field only):
  Colormap colormap = Colormap::Viridis;
  double range_lo = 0, range_hi = 0;  // colour range; lo == hi (the default) means the field's min..max
  std::string units;                  // printed under the colour bar, e.g. "mm"
  bool colorbar = true;
};

// Where render_mesh puts things: the mesh viewport and, with a field and opt.colorbar, the bar's
// gradient rectangle (top row = range_hi colour, bottom row = range_lo colour).
struct RenderLayout {
  Rect view;
  Rect bar;  // empty when there is no bar
  int text_scale = 1;
};
RenderLayout render_layout(const RenderOptions& opt, bool with_field);

// V: #V by 3 vertex positions; F: #F by 3 vertex indices (0-based). Throws mg::Error on an empty
// mesh, an index out of range or a non-finite coordinate, and on options out of range.
Image render_mesh(const Vertices& V, const Faces& F, const RenderOptions& opt);

// field: #V per-vertex values, interpolated across each triangle (perspective-correct) and mapped
// through opt.colormap on [lo, hi] (values outside are clamped to the ends). If lo == hi after
// resolving the range, every pixel gets the middle colour. Non-finite field values throw.
Image render_mesh(const Vertices& V, const Faces& F, const Eigen::VectorXd& field, const RenderOptions& opt);

}  // namespace mg::mesh
