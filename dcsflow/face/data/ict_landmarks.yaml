# The default landmark set (mpeg4_landmarks.yaml) placed on the ICT generic head (ict_skin.npz):
# one vertex id per landmark. The ids were chosen on the neutral head by these rules:
#   - where the iBUG-68 annotation of ICT-FaceKit (vertex_indices.json) has the point, its vertex,
#     mapped to MPEG-4 as in the repository's data/mpeg4/ibug68_to_mpeg4.csv (eos); eyelid centres (3.1-3.4)
#     and the outer-lip midpoints (8.5-8.8) are the vertices nearest the mean of the two iBUG points
#     beside them; 2.11-2.14 are iBUG 10, 8, 14 and 4;
#   - the brow tops 4.3/4.4 sit 3 mm above iBUG 25/20 (MPEG-4 puts them on top of the brow);
#   - 2.10, the cheeks 5.1-5.4, the forehead points: the most forward skin vertex at a given
#     (x, y): half-way down from the lower lip to the chin; half-way between eye and mouth corners
#     and 6 mm outwards; 18 mm below the outer eye corners; 30-35 mm above the brows;
#   - ears: on the rim (more than 82 mm from the midline) the highest (10.1) and rearmost (10.3)
#     vertex, the lowest vertex of the lobe (10.5), and the ear vertices nearest (72, -16, 6) and
#     (78, 32, 7) mm for the lobe's and the top's join to the face (10.7, 10.9); mirrored for the
#     right ear;
#   - temples: 18 mm out, 12 mm up and 22 mm back from the outer eye corners; the nose bridge is
#     iBUG 28.
model: ict-skin
set: mpeg4-dcs
vertices:
  "2.1": 966
  "2.10": 968
  "2.11": 3661
  "2.12": 1447
  "2.13": 2608
  "2.14": 367
  "2.2": 5533
  "2.3": 5517
  "2.4": 6207
  "2.5": 5702
  "2.6": 6216
  "2.7": 5711
  "2.8": 6470
  "2.9": 5966
  "3.1": 4161
  "3.2": 1961
  "3.3": 3768
  "3.4": 1554
  "3.7": 3721
  "3.8": 1528
  "3.11": 3742
  "3.12": 1507
  "4.1": 3615
  "4.2": 1401
  "4.3": 2680
  "4.4": 439
  "4.5": 2509
  "4.6": 268
  "5.1": 4408
  "5.2": 2217
  "5.3": 4359
  "5.4": 2166
  "8.1": 0
  "8.2": 5518
  "8.3": 6213
  "8.4": 5708
  "8.5": 6273
  "8.6": 5768
  "8.7": 6375
  "8.8": 5870
  "9.1": 3360
  "9.2": 1140
  "9.3": 4857
  "9.15": 1147
  "10.1": 6844
  "10.3": 6836
  "10.5": 6735
  "10.7": 6727
  "10.9": 7427
  "10.2": 7571
  "10.4": 7563
  "10.6": 7462
  "10.8": 7454
  "10.10": 8154
  "forehead_c": 8315
  "forehead_l": 4021
  "forehead_r": 1818
  "temple_l": 2971
  "temple_r": 730
  "nose_bridge": 978
