# The default landmark set of dcsflow: what the FAP encoder, the trackers and the conformer use.
#
# ids: the MPEG-4 feature-point number (ISO/IEC 14496-2 Annex C, group.index) where one exists;
# extra points in static regions have plain names. Left and right are the subject's own
# (MPEG-4's convention: 3.7 is the outer corner of the LEFT eye, on the +x side).
# Numbers and meanings follow the tables in the repository's data/mpeg4 (fdp_points.csv); of the
# points used here, 2.11-2.14 and 10.3/10.7/10.9 (and twins) have their meaning confirmed but the
# index from memory, 10.5/10.6 are unverified (see that file's status column).
#
# Regions:
#   jaw, inner_lip, outer_lip, eyes, brows, cheeks, nose: the feature points the FAPs move
#     (the paper, section 5.4; the cheek points are kept for the conformer, their FAPs are not encoded);
#   ears: five points around each ear (top, back, lobe, the lobe's join to the face, the top join
#     to the face): their mean is the head's pivot, the top joins are rigid (the paper, section 5.2-5.3);
#   static: points on regions that do not move with expression (forehead, temples, nose bridge),
#     which stabilise the conformed mesh between frames (the paper, section 3, figure 5).
#
# The six rigid landmarks of the paper's section 5.3 are the eye corners 3.7, 3.8, 3.11, 3.12 and the
# top joins of the ears 10.9, 10.10: the FAP encoder takes them from these ids.
name: mpeg4-dcs
points:
  - {id: "2.1", name: chin_bottom, region: jaw}
  - {id: "2.10", name: chin_boss, region: jaw}
  - {id: "2.11", name: chin_corner_l, region: jaw}
  - {id: "2.12", name: chin_corner_r, region: jaw}
  - {id: "2.13", name: jaw_corner_l, region: jaw}
  - {id: "2.14", name: jaw_corner_r, region: jaw}
  - {id: "2.2", name: inner_upper_lip_mid, region: inner_lip}
  - {id: "2.3", name: inner_lower_lip_mid, region: inner_lip}
  - {id: "2.4", name: inner_lip_corner_l, region: inner_lip}
  - {id: "2.5", name: inner_lip_corner_r, region: inner_lip}
  - {id: "2.6", name: inner_upper_lip_l, region: inner_lip}
  - {id: "2.7", name: inner_upper_lip_r, region: inner_lip}
  - {id: "2.8", name: inner_lower_lip_l, region: inner_lip}
  - {id: "2.9", name: inner_lower_lip_r, region: inner_lip}
  - {id: "3.1", name: upper_eyelid_l, region: eyes}
  - {id: "3.2", name: upper_eyelid_r, region: eyes}
  - {id: "3.3", name: lower_eyelid_l, region: eyes}
  - {id: "3.4", name: lower_eyelid_r, region: eyes}
  - {id: "3.7", name: eye_outer_corner_l, region: eyes}
  - {id: "3.8", name: eye_inner_corner_r, region: eyes}
  - {id: "3.11", name: eye_inner_corner_l, region: eyes}
  - {id: "3.12", name: eye_outer_corner_r, region: eyes}
  - {id: "4.1", name: brow_inner_l, region: brows}
  - {id: "4.2", name: brow_inner_r, region: brows}
  - {id: "4.3", name: brow_top_l, region: brows}
  - {id: "4.4", name: brow_top_r, region: brows}
  - {id: "4.5", name: brow_outer_l, region: brows}
  - {id: "4.6", name: brow_outer_r, region: brows}
  - {id: "5.1", name: cheek_l, region: cheeks}
  - {id: "5.2", name: cheek_r, region: cheeks}
  - {id: "5.3", name: cheekbone_l, region: cheeks}
  - {id: "5.4", name: cheekbone_r, region: cheeks}
  - {id: "8.1", name: outer_upper_lip_mid, region: outer_lip}
  - {id: "8.2", name: outer_lower_lip_mid, region: outer_lip}
  - {id: "8.3", name: lip_corner_l, region: outer_lip}
  - {id: "8.4", name: lip_corner_r, region: outer_lip}
  - {id: "8.5", name: outer_upper_lip_l, region: outer_lip}
  - {id: "8.6", name: outer_upper_lip_r, region: outer_lip}
  - {id: "8.7", name: outer_lower_lip_l, region: outer_lip}
  - {id: "8.8", name: outer_lower_lip_r, region: outer_lip}
  - {id: "9.1", name: nostril_l, region: nose}
  - {id: "9.2", name: nostril_r, region: nose}
  - {id: "9.3", name: nose_tip, region: nose}
  - {id: "9.15", name: nose_lip_junction, region: nose}
  - {id: "10.1", name: ear_top_l, region: ears}
  - {id: "10.3", name: ear_back_l, region: ears}
  - {id: "10.5", name: ear_lobe_l, region: ears}
  - {id: "10.7", name: ear_lobe_join_l, region: ears}
  - {id: "10.9", name: ear_top_join_l, region: ears}
  - {id: "10.2", name: ear_top_r, region: ears}
  - {id: "10.4", name: ear_back_r, region: ears}
  - {id: "10.6", name: ear_lobe_r, region: ears}
  - {id: "10.8", name: ear_lobe_join_r, region: ears}
  - {id: "10.10", name: ear_top_join_r, region: ears}
  - {id: "forehead_c", name: forehead_centre, region: static}
  - {id: "forehead_l", name: forehead_left, region: static}
  - {id: "forehead_r", name: forehead_right, region: static}
  - {id: "temple_l", name: temple_left, region: static}
  - {id: "temple_r", name: temple_right, region: static}
  - {id: "nose_bridge", name: nose_bridge, region: static}
# Polylines through the points, drawn by the pre-visualisation and by pictures of landmarks.
outlines:
  eye_l: ["3.7", "3.1", "3.11", "3.3", "3.7"]
  eye_r: ["3.12", "3.2", "3.8", "3.4", "3.12"]
  brow_l: ["4.1", "4.3", "4.5"]
  brow_r: ["4.2", "4.4", "4.6"]
  nose: ["nose_bridge", "9.3", "9.15"]
  nostrils: ["9.2", "9.15", "9.1"]
  outer_lip: ["8.3", "8.5", "8.1", "8.6", "8.4", "8.8", "8.2", "8.7", "8.3"]
  inner_upper_lip: ["2.4", "2.6", "2.2", "2.7", "2.5"]
  inner_lower_lip: ["2.4", "2.8", "2.3", "2.9", "2.5"]
  jaw: ["2.13", "2.11", "2.1", "2.12", "2.14"]
  chin: ["8.2", "2.10", "2.1"]
  ear_l: ["10.9", "10.1", "10.3", "10.5", "10.7"]
  ear_r: ["10.10", "10.2", "10.4", "10.6", "10.8"]
